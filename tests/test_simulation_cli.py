"""`workbench simulate`: the result folder it writes; bad input refused with one line, exit 2, nothing written."""

import json

import pyarrow.parquet as pq
import pytest

from workbench.cli import main


def test_simulate_writes_a_result_folder_with_signals_summary_and_figure(tmp_path, capsys):
    out = tmp_path / "sim"
    rc = main(["simulate", "--scenario", "step", "--duration", "0.05s", "--rate", "500",  # default method: ida
               "--param", "stroke_half=40 mm",
               "--fault", "magnet=0.1", "--signals", "all", "--out", str(out), "--json"])
    assert rc == 0
    printed = json.loads(capsys.readouterr().out)
    for name in ("manifest.json", "summary.json", "signals.parquet", "states.parquet", "response.svg",
                 "response.png"):
        assert (out / name).is_file(), name
    table = pq.read_table(out / "signals.parquet")
    assert table.num_rows == 26  # 0.05 s at 500 Hz, both ends
    for channel in ("time", "position_command", "rod_position", "spool_position", "p1", "p2", "leak_flow"):
        assert channel in table.column_names
    summary = json.loads((out / "summary.json").read_text())
    # the headline numbers are the data's: recomputed here from signals.parquet
    cols = table.to_pydict()
    assert summary["max_p1_bar"] == pytest.approx(max(cols["p1"]) / 1e5, rel=1e-9)
    assert summary["final_position_mm"] == pytest.approx(cols["rod_position"][-1] * 1e3, rel=1e-9, abs=1e-12)
    assert summary["max_abs_delta_p_bar"] == pytest.approx(
        max(abs(a - b) for a, b in zip(cols["p1"], cols["p2"], strict=True)) / 1e5, rel=1e-6)
    assert summary["kind"] == "simulate" and summary["method"]["integrator"] == summary["integrator"] == "ida"
    assert summary["solver_stats"]["engine"] == "sundials-ida"  # the direct driver ran, not the fallback
    assert summary["duration_s"] == pytest.approx(0.05)
    assert summary["max_p1_bar"] == pytest.approx(printed["max_p1_bar"])
    assert summary["units"]["p1"] == "Pa"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["parameter_values"]["fault_magnet"] == pytest.approx(0.1)


def test_bad_scenario_file_is_one_line_exit_2_and_no_folder(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[segment]]\ntype = "sine"\namplitude_mm = 1\nfrequncy_hz = 2\nduration_s = 1\n')
    out = tmp_path / "never"
    rc = main(["simulate", "--scenario", str(bad), "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.strip() == f"error: {bad}: key segment[0].frequncy_hz: unknown key"
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.toml"]


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (["--param", "no_such=3"], "error: --param no_such: unknown parameter"),
        (["--param", "stroke_half"], "error: --param: expected NAME=VALUE, got 'stroke_half'"),
        (["--fault", "gremlins=0.5"], "error: --fault gremlins: unknown fault (known: "),
        (["--duration", "ten"], "error: --duration: 'ten' is not a number with a unit"),
        (["--method", "euler"], "error: --method: unknown method 'euler'"),
    ],
)
def test_bad_flags_are_one_line_and_exit_2(tmp_path, capsys, args, line):
    out = tmp_path / "never"
    rc = main(["simulate", "--scenario", "step", "--out", str(out), *args])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(line) and "\n" not in err
    assert not out.exists()


def test_an_integrator_failure_is_one_line_exit_1_and_no_folder(tmp_path, capsys):
    """A tolerance no integrator can meet (1e-18, below the double-precision unit roundoff): IDA fails at its
    first step, the command ends with exit code 1 (a computation failure, not bad input) and one error line,
    and nothing is left where the folder was to be written."""
    out = tmp_path / "sim"
    rc = main(["simulate", "--scenario", "step", "--duration", "0.05s", "--rtol", "1e-18", "--out", str(out)])
    assert rc == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: ida failed at t = 0 s: IDA_") and "Traceback" not in "\n".join(err)
    assert list(tmp_path.iterdir()) == []


def test_a_scenario_file_runs_with_the_fixed_step_method(tmp_path, capsys):
    scen = tmp_path / "short.toml"
    scen.write_text('supply_pressure_bar = 300.0\n[[segment]]\ntype = "step"\namplitude_mm = 1.0\n'
                    'duration_s = 0.03\n')
    out = tmp_path / "sim"
    assert main(["simulate", "--scenario", str(scen), "--method", "fixed", "--step", "0.5 ms", "--out", str(out),
                 "--json"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["integrator"] == "fixed" and summary["method"]["step_s"] == pytest.approx(5e-4)
    table = pq.read_table(out / "signals.parquet")
    assert table.column("supply_pressure")[0].as_py() == pytest.approx(300e5)
    manifest = json.loads((out / "manifest.json").read_text())
    assert str(scen) in manifest["inputs"]  # the scenario file's checksum is recorded


def test_params_file_values_are_used_and_recorded(tmp_path, capsys):
    from workbench.model.parameters import ParameterSet

    calibrated = tmp_path / "calibrated.toml"
    ParameterSet.nominal().replace(h_leak=20e-6).to_toml(calibrated)
    out = tmp_path / "sim"
    assert main(["simulate", "--scenario", "step", "--duration", "0.02 s", "--method", "idas",
                 "--params-file", str(calibrated), "--param", "stroke_half=38 mm", "--out", str(out)]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    values = manifest["config"]["parameter_values"]
    assert values["h_leak"] == pytest.approx(20e-6)  # from the file
    assert values["stroke_half"] == pytest.approx(0.038)  # --param applies on top of the file
    assert str(calibrated) in manifest["inputs"]


def test_a_scenario_file_can_fail_a_controller_lane(tmp_path, capsys):
    scen = tmp_path / "lane.toml"
    scen.write_text('lane_2_health = 0.0\n[[segment]]\ntype = "step"\namplitude_mm = 1.0\nduration_s = 0.05\n')
    out = tmp_path / "sim"
    assert main(["simulate", "--scenario", str(scen), "--out", str(out)]) == 0
    table = pq.read_table(out / "signals.parquet")
    assert max(abs(v) for v in table.column("coil_current_2").to_pylist()) < 1e-12
    assert max(abs(v) for v in table.column("coil_current_1").to_pylist()) > 1e-3  # lane 1 drives the step
    capsys.readouterr()
    bad = tmp_path / "bad.toml"
    bad.write_text('lane_1_health = 2\n[[segment]]\ntype = "hold"\nduration_s = 0.05\n')
    assert main(["simulate", "--scenario", str(bad), "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: {bad}: key lane_1_health: Input should be less than or equal to 1"
    assert not (tmp_path / "never").exists()
