"""Checks of an exported FMU under FMPy: the validator, agreement with `workbench.simulation.simulate`, seal gap.

- `validation_problems`: `fmpy.validation.validate_fmu` (an empty list is a valid FMU).
- `compare_scenario`: FMPy (CVode on the model-exchange FMU) and `simulate` (SUNDIALS IDA on the model's DAE
  with the implicit leak flow) on the same inputs and parameters; the error of each signal is
  max|FMU - reference| / (max(reference) - min(reference)) on a 1 kHz grid.
- `check_seal_gap`: the leak flow the FMU gives with the tunable `h_leak` changed against the model's at the same
  steady state.
- `check_fmu`: all of them with verdicts against `AGREEMENT_TOLERANCE`.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from bench_data.errors import BadInputError, ComputationError

#: Signals compared between the FMU and `simulate`.
COMPARED_SIGNALS = ("rod_position", "spool_position", "p1", "p2")
#: Largest error allowed, as a fraction of the signal's range in the reference run (the issue's 1e-3).
AGREEMENT_TOLERANCE = 1e-3
#: Relative tolerance of both integrators in the comparison (tight, so the comparison measures the FMU).
CHECK_RTOL = 1e-8
#: Relative tolerance of the scipy Radau run of the FMU (1e-8 took ~40 s per 0.5 s on a loaded machine).
FMU_RTOL = 1e-6
#: Spacing (s) of the input samples handed to FMPy, which interpolates them linearly.
INPUT_SPACING = 1e-4


def _fmpy():
    try:
        import fmpy
        import fmpy.validation  # noqa: F401
    except ImportError:
        raise BadInputError("fmpy", "FMPy is not installed (pip install 'ehsa-workbench[fmu]')") from None
    return fmpy


def validation_problems(fmu: str | Path) -> list[str]:
    """The problems `fmpy.validation.validate_fmu` reports for the FMU file (first line of each)."""
    _fmpy()
    from fmpy.validation import validate_fmu

    return [str(p).strip().splitlines()[0] for p in validate_fmu(str(fmu))]


def check_scenarios(params) -> dict:
    """The three check scenarios as `InputSignals`: a step (20 % of the half stroke), a 1 Hz sine (10 %) and a
    20 kN load step (rod held at 0)."""
    from workbench.simulation.scenarios import Scenario, Segment, builtin_scenario, half_stroke

    hs = half_stroke(params)
    load_step = Scenario("load-step", (Segment("hold", 0.1), Segment("hold", 0.005, load_force=20e3),
                                       Segment("hold", 0.395)), description="20 kN load step, rod held at 0")
    return {"step": builtin_scenario("step", 0.5, half_stroke=hs).inputs(),
            "sine": builtin_scenario("sine", 1.0, half_stroke=hs).inputs(),
            "load-step": load_step.inputs()}


def fmpy_job(fmu: str | Path, signals, *, output: Sequence[str], rate: float = 1000.0,
             start_values: Mapping[str, float] | None = None, rtol: float = CHECK_RTOL,
             driver: str = "continuous") -> dict:
    """One FMPy run of the FMU (the keyword arguments of `fmpy_worker.run_job`): CVode with the inputs
    `signals` (an `InputSignals`, sampled every `INPUT_SPACING` s and interpolated linearly by FMPy), outputs
    every 1/`rate` s, `start_values` {variable: value} set before initialisation. `driver`: "continuous"
    (FMPy's FMI 3 calls, scipy Radau, inputs continuous: `fmpy_worker.run_job_continuous`) or "fmpy-cvode"
    (`fmpy.simulate_fmu`, which holds model-exchange inputs over each output interval)."""
    from workbench.model.ehsa import INPUT_NAMES

    t0, t1 = float(signals.time[0]), float(signals.time[-1])
    t = np.linspace(t0, t1, int(round((t1 - t0) / INPUT_SPACING)) + 1)
    values = signals.sample(t, INPUT_NAMES)
    table = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in INPUT_NAMES])
    table["time"] = t
    for i, name in enumerate(INPUT_NAMES):
        table[name] = values[i]
    return {"fmu": str(Path(fmu).resolve()), "table": table, "t0": t0, "t1": t1, "rate": float(rate),
            "output": list(output), "start_values": {k: float(v) for k, v in (start_values or {}).items()},
            "rtol": float(rtol), "driver": driver}


def run_fmpy(jobs: Sequence[dict]) -> list[tuple[dict, float]]:
    """Run FMPy jobs (`fmpy_job`) in one fresh Python process (`fmpy_worker`): [(outputs, wall s)] in order.
    `ComputationError` with FMPy's message if one fails."""
    _fmpy()
    with tempfile.TemporaryDirectory(prefix="ehsa-fmpy-") as tmp:
        jobs_path, out_path = Path(tmp) / "jobs.pkl", Path(tmp) / "out.pkl"
        with open(jobs_path, "wb") as fh:
            pickle.dump(list(jobs), fh)
        run = subprocess.run([sys.executable, "-m", "workbench.fmu.fmpy_worker", str(jobs_path), str(out_path)],
                             capture_output=True, text=True, check=False, env=_child_env())
        if run.returncode != 0 or not out_path.is_file():
            lines = (run.stderr or "").strip().splitlines()
            raise ComputationError(f"FMPy worker failed (exit {run.returncode}): {lines[-1] if lines else ''}")
        with open(out_path, "rb") as fh:
            results = pickle.load(fh)
    if isinstance(results, str):
        raise ComputationError(f"FMPy: {results}")
    return results


def _child_env() -> dict:
    """The environment of the worker, with this process's import path first (so it imports this workbench)."""
    root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
    return env


def _errors(reference, got: Mapping[str, np.ndarray], grid: np.ndarray, t: np.ndarray,
            names: Sequence[str]) -> dict[str, float]:
    errors = {}
    for name in names:
        r = np.asarray(reference[name])
        g = np.interp(grid, t, got[name])  # FMPy's grid is the same one; interp only guards its last sample
        span = float(np.max(r) - np.min(r))
        errors[name] = float(np.max(np.abs(g - r)) / span) if span > 0 else float(np.max(np.abs(g - r)))
    return errors


def compare_scenarios(fmu: str | Path, params, scenarios: Mapping[str, object], *, standby: bool = False,
                      signals_compared: Sequence[str] = COMPARED_SIGNALS, rate: float = 1000.0,
                      driver: str = "continuous", tunable: Sequence[str] = ()) -> dict:
    """Errors of the FMU against `simulate` of `params` on each input history of `scenarios` ({name:
    InputSignals}): {name: {"errors": {signal: max error / reference range}, "range", wall times (s)}}.

    `tunable`: parameter names set in the FMU to their values in `params` before each run (e.g. a fault
    severity); the FMU's states then start at the model's steady state for `params` at the scenario's first
    inputs (the FMU's built-in start is the steady state of the parameters it was exported with)."""
    from workbench.fmu.export import STATE_PREFIX, fmu_model
    from workbench.simulation.simulate import simulate

    model = fmu_model(standby)
    jobs = []
    for sig in scenarios.values():
        starts = {}
        if tunable:
            x0, _ = model.initial_state(params, sig.sample(sig.time[:1], model.input_names)[:, 0])
            starts = {n: float(params[n]) for n in tunable}
            starts.update({STATE_PREFIX + n: v for n, v in zip(model.state_names, model.to_si(x0), strict=True)})
        jobs.append(fmpy_job(fmu, sig, output=signals_compared, rate=rate, driver=driver, rtol=FMU_RTOL,
                             start_values=starts))
    fmu_runs = run_fmpy(jobs)
    out = {}
    for (name, sig), (got, fmu_wall) in zip(scenarios.items(), fmu_runs, strict=True):
        grid = np.linspace(float(sig.time[0]), float(sig.time[-1]), int(round(sig.duration * rate)) + 1)
        wall = time.perf_counter()
        ref = simulate(model, params, sig, grid=grid, rtol=CHECK_RTOL)
        ref_wall = time.perf_counter() - wall
        out[name] = {"errors": _errors(ref, got, grid, got["time"], signals_compared),
                     "range": {n: float(np.ptp(ref[n])) for n in signals_compared},
                     "fmu_wall_s": fmu_wall, "reference_wall_s": ref_wall, "duration_s": float(sig.duration)}
    return out


def check_seal_gap(fmu: str | Path, params, *, factor: float = 2.0, load_force: float = 20e3,
                   standby: bool = False, hold: float = 0.05) -> dict:
    """Leak flow (m^3/s) of the FMU and of the model with `h_leak` at its value and `factor` times it.

    For each gap the model's steady state at `load_force` (N) is the FMU's start (its states are settable),
    FMPy runs `hold` s at constant inputs with the FMU's parameter `h_leak` set, and the FMU's last leak flow is
    compared with the model's steady leak flow. An FMU that ignored the parameter would give the same leak for
    both gaps."""
    from workbench.fmu.export import STATE_PREFIX, fmu_model
    from workbench.simulation.inputs import InputSignals

    model = fmu_model(standby)
    u = model.inputs(load_force=load_force)
    gaps = (float(params["h_leak"]), factor * float(params["h_leak"]))
    jobs, expected = [], []
    for h in gaps:
        p = params.replace(h_leak=h)
        x0, z0 = model.initial_state(p, u)
        expected.append(float(model.outputs(x0, z0, u, p)["leak_flow"]))
        starts = {"h_leak": h, **{STATE_PREFIX + n: v for n, v in zip(model.state_names, model.to_si(x0),
                                                                      strict=True)}}
        jobs.append(fmpy_job(fmu, InputSignals.constant(hold, load_force=load_force), output=["leak_flow"],
                             start_values=starts))
    got = [float(res["leak_flow"][-1]) for res, _ in run_fmpy(jobs)]
    rows = [{"h_leak_m": h, "model_leak_flow_m3_s": e, "fmu_leak_flow_m3_s": g}
            for h, e, g in zip(gaps, expected, got, strict=True)]
    worst = max(abs(g - e) / abs(e) for e, g in zip(expected, got, strict=True))
    return {"rows": rows, "model_ratio": expected[1] / expected[0], "fmu_ratio": got[1] / got[0],
            "worst_relative_error": worst}


def check_fmu(fmu: str | Path, params, *, standby: bool = False,
              tolerance: float = AGREEMENT_TOLERANCE) -> dict:
    """Every check of an exported FMU, with a verdict each and `passed` overall (JSON-ready dict)."""
    problems = validation_problems(fmu)
    scenarios = {}
    scenarios = compare_scenarios(fmu, params, check_scenarios(params), standby=standby)
    for result in scenarios.values():
        result["passed"] = bool(max(result["errors"].values()) <= tolerance)
    seal = check_seal_gap(fmu, params, standby=standby)
    seal["passed"] = bool(seal["worst_relative_error"] <= tolerance)
    checks = {"validation": {"problems": problems, "passed": not problems},
              "agreement": {"tolerance": tolerance, "signals": list(COMPARED_SIGNALS), "scenarios": scenarios},
              "seal_gap": seal}
    checks["passed"] = bool(not problems and all(s["passed"] for s in scenarios.values()) and seal["passed"])
    return checks
