"""DOE on the real model: responses, the point's conditions, the `doe` folder, the CLI (bad files, status,
analyze) and a 48-point sweep whose worker is killed mid-run."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench_data.errors import BadInputError
from workbench.cli import main
from workbench.doe import designs, doe_status, make_factor, make_sweep, read_points, run_doe_to_folder
from workbench.doe.responses import evaluate_point, f_haleak, point_context, settling_time
from workbench.doe.run import store_for

ROOT = Path(__file__).resolve().parents[1]
LPM = 1e-3 / 60  # m^3/s per L/min


# --- the response functions on signals with a known answer ------------------------------------------------


def test_f_haleak_is_the_ratio_of_rms_over_the_slow_windows_only():
    t = np.arange(0, 4.0, 1e-3)
    spool = np.where(t < 2, 2e-6, 4e-6)  # m
    dp = np.full_like(t, 1e7)  # Pa
    speed = np.where((t >= 3) & (t < 4), 5e-3, 1e-3)  # the last window is too fast
    # windows [0,1), [1,2): 2e-6/1e7 = 2e-13; [2,3): 4e-13; [3,4) excluded -> mean (2 + 2 + 4)/3 e-13
    f = f_haleak(t, spool, dp, speed, window_s=1.0, speed_threshold=2e-3)
    assert f == pytest.approx(8e-13 / 3)
    assert f_haleak(t, spool, dp, speed, window_s=1.0, speed_threshold=2e-3, start=1.0) == pytest.approx(3e-13)
    assert math.isnan(f_haleak(t, spool, dp, speed + 1.0, window_s=1.0, speed_threshold=2e-3))


def test_settling_time_of_a_first_order_step_is_tau_ln_50():
    t = np.arange(0, 3.0, 1e-4)
    tau, t0 = 0.1, 0.5
    c = np.where(t >= t0, 1.0, 0.0)
    y = np.where(t >= t0, 1 - np.exp(-(t - t0) / tau), 0.0)
    assert settling_time(t, c, y) == pytest.approx(tau * math.log(50), abs=2e-4)
    assert math.isnan(settling_time(t, np.zeros_like(t), y))


# --- the point's conditions on the real model --------------------------------------------------------------


def _setup(factors, responses, **extra):
    sweep = make_sweep(designs.explicit_points(factors, [[f.levels[0] for f in factors]]), responses, **extra)
    return sweep.task_setup()


def test_point_conditions_supply_load_leakage_temperature():
    from workbench.model.parameters import ParameterSet
    from workbench.simulation.inputs import DEFAULT_INPUTS

    fs = [make_factor("supply", unit="%", levels=[90]), make_factor("load", unit="%", levels=[30]),
          make_factor("leakage", unit="L/min", levels=[2]), make_factor("temperature", unit="degC", levels=[60])]
    setup = _setup(fs, ["leak_270bar"])
    ctx = point_context(setup, {"supply": 0.9, "load": 0.3, "leakage": 2 * LPM, "temperature": 333.15})
    P = ParameterSet.nominal()
    ps = 0.9 * DEFAULT_INPUTS["supply_pressure"]
    stall = P["piston_area_extend"] * ps - P["piston_area_retract"] * DEFAULT_INPUTS["return_pressure"]
    assert ctx.supply_pressure == pytest.approx(ps) and ctx.scenario.supply_pressure == pytest.approx(ps)
    assert ctx.load_force == pytest.approx(0.3 * stall) and ctx.oil_temperature == 333.15
    assert ctx.params["h_leak"] > P["h_leak"]  # a 2 L/min seal is wider than the healthy one (~0.1 L/min)
    # the seal gap found for 2 L/min passes 2 L/min at 270 bar through the seal model
    assert evaluate_point(setup, {"supply": 0.9, "load": 0.3, "leakage": 2 * LPM, "temperature": 333.15})[
        "leak_270bar"] == pytest.approx(2 * LPM, rel=1e-6)
    with pytest.raises(BadInputError, match="outside its bounds"):
        point_context(_setup([make_factor("magnet", levels=[0.1])], ["leak_270bar"]), {"magnet": 5.0})


def test_f_haleak_grows_with_leakage_under_load_and_pressure_gain_falls():
    fs = [make_factor("load", unit="%", levels=[30]), make_factor("leakage", unit="L/min", levels=[0])]
    setup = _setup(fs, ["f_HALeak", "pressure_gain", "tracking_error"])
    tight = evaluate_point(setup, {"load": 0.3, "leakage": 0.0})
    leaky = evaluate_point(setup, {"load": 0.3, "leakage": 3 * LPM})
    # seed section 4.1: the leak lowers the pressure drop, the loop opens the spool: f_HALeak rises
    assert leaky["f_HALeak"] > 1.5 * tight["f_HALeak"] > 0
    assert leaky["pressure_gain"] < tight["pressure_gain"]
    assert 0 < tight["tracking_error"] < 1e-3  # m


# --- the doe folder, the CLI -------------------------------------------------------------------------------

SWEEP = """
name = "small"
responses = ["leak_270bar", "pressure_gain"]
[[factor]]
name = "supply"
unit = "%"
levels = [85, 100]
[[factor]]
name = "leakage"
unit = "L/min"
levels = [1, 3]
[design]
type = "full-factorial"
"""


def test_doe_folder_table_status_rerun_and_analysis(tmp_path):
    from workbench.doe import load_sweep
    from workbench.doe.responses import evaluate_point as task
    from workbench.sweep import point_key, run_sweep

    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    sweep = load_sweep(path)
    out = tmp_path / "out"
    # an interrupted earlier run stored the first point: the run skips it
    run_sweep(task, sweep.points()[:1], store_for(out), scheduler="inline", progress=False)
    run_sweep(task, [{**sweep.points()[0], "x": {"supply": 0.9, "leakage": LPM}}], store_for(out),
              scheduler="inline", progress=False)  # a point of another sweep: not counted
    keys = [point_key(p, task) for p in sweep.points()]
    (store_for(out) / "sweep.json").write_text(json.dumps({"points": 4, "keys": keys, "sweep": {"name": "small"}}))
    assert doe_status(out) == {"folder": str(out), "state": "incomplete", "points": 4, "distinct": 4, "done": 1,
                               "failed": 0, "remaining": 3, "name": "small"}
    summary = run_doe_to_folder(sweep, out, scheduler="inline", progress=False)
    assert (summary["points"], summary["done"], summary["skipped"], summary["computed"]) == (4, 4, 1, 3)
    assert not store_for(out).exists()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "doe" and str(path) in manifest["inputs"]
    t = pd.read_parquet(out / "points.parquet")
    assert list(t["supply"]) == [85.0, 85.0, 100.0, 100.0] and list(t["leakage"]) == [1.0, 3.0, 1.0, 3.0]
    np.testing.assert_allclose(t["leakage_si"], t["leakage"] * LPM)
    np.testing.assert_allclose(t["leak_270bar"], t["leakage_si"], rtol=1e-6)
    assert set(t["status"]) == {"done"} and t["key"].is_unique
    assert read_points(out).equals(t)
    assert doe_status(out)["state"] == "complete"
    with pytest.raises(BadInputError, match="holds an earlier result"):
        run_doe_to_folder(sweep, out, scheduler="inline", progress=False)
    assert main(["-q", "doe", "analyze", str(out)]) == 0
    result = json.loads((out / "analysis" / "analysis.json").read_text())
    eff = result["responses"]["pressure_gain"]["effects"]
    assert eff["leakage"] < 0  # more leakage, less pressure gain
    assert (out / "analysis" / "main_effects_pressure_gain.svg").exists()
    # the leakage effect is the response's change over the leakage span (two-level design: exact)
    kp = t.set_index(["supply", "leakage"])["pressure_gain"]
    hand = ((kp[85, 3] + kp[100, 3]) - (kp[85, 1] + kp[100, 1])) / 2
    assert eff["leakage"] == pytest.approx(hand, rel=1e-9)


@pytest.mark.parametrize(("old", "new", "message"), [
    ('name = "leakage"', 'name = "leak_age"', "factor[1] leak_age: 'leak_age' is an unknown factor"),
    ("levels = [85, 100]", "levels = [85, 120]",
     "factor[0] supply.levels[1]: level 120 % is outside the bounds of supply [50, 110] %"),
    ('unit = "L/min"', 'unit = "L/mni"', "factor[1] leakage: unit 'L/mni' is not a known unit"),
])
def test_bad_sweep_files_one_line_exit_2_nothing_written(tmp_path, capsys, old, new, message):
    path = tmp_path / "bad.toml"
    path.write_text(SWEEP.replace(old, new))
    out = tmp_path / "out"
    assert main(["doe", "run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith(f"error: {path}: {message}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]  # refused before the store or folder


def test_status_of_a_folder_with_nothing_is_a_clear_error(tmp_path, capsys):
    assert main(["doe", "status", str(tmp_path / "none")]) == 2
    assert capsys.readouterr().err.strip() == f"error: {tmp_path / 'none'}: no doe result folder and no sweep " \
                                              "running to it"


# --- the real model, 48 points, a worker killed mid-run -----------------------------------------------------


def _children(pid: int) -> list[int]:
    import psutil

    try:
        return [c.pid for c in psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


@pytest.mark.slow
def test_48_point_bench_grid_completes_when_a_worker_is_killed(tmp_path):
    import psutil

    sweep = (ROOT / "examples" / "bench_grid.toml").read_text().replace("duration_s = 5.0", "duration_s = 2.0")
    path = tmp_path / "grid.toml"
    path.write_text(sweep)
    out = tmp_path / "grid"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "workbench", "-q", "doe", "run", str(path), "--out", str(out),
                             "--workers", "2", "--json"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    store = store_for(out)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and len(list(store.glob("*.pkl"))) < 6 and proc.poll() is None:
        time.sleep(0.1)
    # a worker process: multiprocessing's spawn entry point, or "dask worker [...]" once setproctitle renames it
    workers = [p for p in _children(proc.pid)
               if any(key in " ".join(psutil.Process(p).cmdline()) for key in ("spawn_main", "dask worker"))]
    assert len(workers) == 2 and len(list(store.glob("*.pkl"))) < 48, "the sweep ended before the kill"
    os.kill(workers[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    summary = json.loads(stdout)
    assert (summary["points"], summary["done"], summary["failed"]) == (48, 48, 0)
    t = read_points(out)
    assert len(t) == 48 and t["key"].is_unique and np.all(np.isfinite(t["f_HALeak"]))
    # the table's numbers are those of the task run here, in this process, for the same point
    from workbench.doe import load_sweep

    pts = load_sweep(path).points()
    for i in (0, 47):
        ref = evaluate_point(**pts[i])
        assert t["f_HALeak"][i] == pytest.approx(ref["f_HALeak"], rel=1e-9)


def test_signals_are_kept_per_point_and_give_the_response_again(tmp_path, capsys):
    fs = [make_factor("load", unit="%"), make_factor("leakage", unit="L/min")]
    sweep = make_sweep(designs.explicit_points(fs, [[30, 0], [30, 3]]), ["tracking_error"], duration_s=2.0,
                       signals=["rod_position", "position_command"])
    out = tmp_path / "sig"
    run_doe_to_folder(sweep, out, scheduler="inline", progress=False)
    sig = pd.read_parquet(out / "signals.parquet")
    pts = read_points(out)
    assert sorted(set(sig["point"])) == [0, 1] and len(sig) == 2 * 2001  # 2 s at 1 kHz, both ends
    for i in (0, 1):
        s = sig[(sig["point"] == i) & (sig["time"] >= 1.0)]  # settle_s = 1 s
        rms = float(np.sqrt(np.mean((s["rod_position"] - s["position_command"]) ** 2)))
        assert pts["tracking_error"][i] == pytest.approx(rms, rel=1e-12)
    assert main(["doe", "status", str(out), "--json"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert (status["state"], status["points"], status["done"], status["remaining"]) == ("complete", 2, 2, 0)
    with pytest.raises(BadInputError, match=r"^setup.signals.rod_positon: not an output of the model$"):
        make_sweep(sweep.design, ["tracking_error"], signals=["rod_positon"])
