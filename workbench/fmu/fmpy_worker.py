"""Runs FMPy simulations in a separate Python process: `python -m workbench.fmu.fmpy_worker JOBS.pkl OUT.pkl`.

FMPy loads its own SUNDIALS libraries, which clash (a segmentation fault in CVodeCreate, seen here) with the
SUNDIALS that `workbench.simulation`'s IDA path loads into the process with RTLD_GLOBAL; a fresh process has
only FMPy's. Each job is the keyword arguments of `run_job`; the output file holds a list of
(outputs {name: array}, wall seconds) or the error line of the job that failed.
"""

from __future__ import annotations

import pickle
import sys
import time

import numpy as np


def run_job(fmu: str, table: np.ndarray, t0: float, t1: float, rate: float, output: list[str],
            start_values: dict, rtol: float) -> tuple[dict, float]:
    """One FMPy simulate_fmu of a model-exchange FMU with CVode: outputs {"time", *output} and the wall time."""
    import fmpy

    wall = time.perf_counter()
    res = fmpy.simulate_fmu(fmu, start_time=t0, stop_time=t1, output_interval=1.0 / rate, relative_tolerance=rtol,
                            input=table, output=output, start_values=start_values, fmi_type="ModelExchange",
                            validate=False)
    wall = time.perf_counter() - wall
    return {n: np.asarray(res[n]) for n in ["time", *output]}, wall


def run_job_continuous(fmu: str, table: np.ndarray, t0: float, t1: float, rate: float, output: list[str],
                       start_values: dict, rtol: float) -> tuple[dict, float]:
    """The FMU loaded and called through FMPy's FMI 3 API (`fmpy.fmi3.FMU3Model`), integrated by scipy's Radau
    with the inputs set at every right-hand-side evaluation (linear interpolation of `table`).

    FMPy's own `simulate_fmu` applies model-exchange inputs only once per output interval (its CVode
    right-hand side does not call `Input.apply`, fmpy 0.3.32), a zero-order hold that delays a 5 ms command
    step by about a millisecond; this driver keeps the inputs continuous, as `workbench.simulation` does."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Model
    from scipy.integrate import solve_ivp

    md = read_model_description(fmu)
    folder = extract(fmu)
    by_name = {v.name: v for v in md.modelVariables}
    states = [v for v in md.modelVariables if v.name.startswith("state.")]
    inputs = [n for n in table.dtype.names if n != "time"]
    in_vr = [by_name[n].valueReference for n in inputs]
    out_vr = [by_name[n].valueReference for n in output]
    nx = len(states)
    inst = FMU3Model(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.modelExchange.modelIdentifier,
                     instanceName="ehsa")
    wall = time.perf_counter()
    try:
        inst.instantiate()
        for name, value in start_values.items():
            inst.setFloat64([by_name[name].valueReference], [float(value)])
        inst.enterInitializationMode(startTime=t0)
        inst.exitInitializationMode()
        inst.enterContinuousTimeMode()
        x0 = np.array(inst.getFloat64([v.valueReference for v in states]))
        nominal = np.array([float(v.nominal) if v.nominal else 1.0 for v in states])
        tt = table["time"]
        cols = np.vstack([table[n] for n in inputs])
        dx = (np.ctypeslib.ctypes.c_double * nx)()

        def set_point(t, x):
            inst.setTime(float(t))
            inst.setFloat64(in_vr, [float(np.interp(t, tt, c)) for c in cols])
            inst.setContinuousStates((np.ctypeslib.ctypes.c_double * nx)(*x), nx)

        def rhs(t, x):
            set_point(t, x)
            inst.getContinuousStateDerivatives(dx, nx)
            return np.array(dx)

        grid = np.linspace(t0, t1, int(round((t1 - t0) * rate)) + 1)
        sol = solve_ivp(rhs, (t0, t1), x0, method="Radau", t_eval=grid, rtol=rtol, atol=nominal * rtol * 10)
        if not sol.success:
            raise RuntimeError(f"scipy Radau on the FMU failed: {sol.message}")
        res = {"time": sol.t}
        ys = []
        for k, t in enumerate(sol.t):
            set_point(t, sol.y[:, k])
            ys.append(inst.getFloat64(out_vr))
        ys = np.array(ys)
        res.update({n: ys[:, i] for i, n in enumerate(output)})
    finally:
        inst.terminate()
        inst.freeInstance()
    wall = time.perf_counter() - wall
    return res, wall


RUNNERS = {"fmpy-cvode": run_job, "continuous": run_job_continuous}


def main(argv: list[str]) -> int:
    jobs_path, out_path = argv
    with open(jobs_path, "rb") as fh:
        jobs = pickle.load(fh)
    try:
        results = [RUNNERS[job.pop("driver", "fmpy-cvode")](**job) for job in jobs]
    except Exception as err:  # reported to the parent as one line
        results = f"{type(err).__name__}: {err}".splitlines()[0]
    with open(out_path, "wb") as fh:
        pickle.dump(results, fh)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
