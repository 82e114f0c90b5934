"""Benchmark: real-time factor of the EHSA simulation paths at matched accuracy, one core.

The full two-actuator model on the 60 s bench sequence sampled at 1 kHz, integrated by CasADi CVODES (ODE form),
CasADi IDAS (DAE), the compiled fixed-step SDIRK2, and `scipy.integrate.solve_ivp` LSODA and BDF calling the
same model's right-hand side and Jacobian through CasADi Functions (`Function.buffer`). Every run is compared
with a tight-tolerance reference (CVODES, rtol 1e-10): the error is the maximum absolute deviation over the run
divided by the signal's range, on rod position and on the chamber pressures p1 and p2.

For each variable-step method the tolerance is tightened from 1e-4 until the error is below the accuracy
target (`TARGET`); its speed at that tolerance is the one compared ("matched accuracy"). The fixed-step method
has no tolerance: its accuracy at each step size is stated next to its speed.

`run()` returns a Markdown section (collected by `benchmarks/run.py`); `python -m benchmarks.bench_simulation`
prints it. Set `EHSA_BENCH_DURATION` (s) for a shorter trial run.
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass

import numpy as np

TARGET = 1e-4  # max error / range on rod position, p1, p2 that counts as "the same accuracy"
SIGNALS = ("rod_position", "p1", "p2")
TOLERANCES = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
FIXED_STEPS = (1e-3, 5e-4, 2.5e-4, 1.25e-4)
RATE = 1000.0


@dataclass
class Row:
    method: str
    setting: str
    wall: float
    rtf: float
    errors: dict
    note: str = ""

    @property
    def worst(self) -> float:
        return max(self.errors.values()) if self.errors else float("nan")


def _errors(result, ref) -> dict:
    out = {}
    for name in SIGNALS:
        r = ref.outputs[name]
        span = float(np.ptp(r)) or float(np.max(np.abs(r))) or 1.0
        out[name] = float(np.max(np.abs(result.outputs[name] - r))) / span
    return out


def _timed(fn):
    t0 = time.perf_counter()
    res = fn()
    return res, time.perf_counter() - t0


def _setup():
    from workbench.model.parameters import ParameterSet
    from workbench.simulation.scenarios import builtin_scenario
    from workbench.simulation.setup import default_model, half_stroke

    params = ParameterSet.nominal()
    duration = float(os.environ.get("EHSA_BENCH_DURATION", "60"))
    scenario = builtin_scenario("bench-sequence", duration, half_stroke=half_stroke(params))
    return default_model(), params, scenario


def _matched(label, run_at, ref, duration) -> list[Row]:
    """Tighten the tolerance until the error meets TARGET; return every attempt (last one is the match)."""
    rows = []
    for tol in TOLERANCES:
        try:
            res, wall = _timed(lambda tol=tol: run_at(tol))
        except Exception as err:  # a failed loose run is a data point, not the end of the benchmark
            rows.append(Row(label, f"rtol {tol:g}", float("nan"), float("nan"), {}, f"failed: {err}"[:80]))
            continue
        row = Row(label, f"rtol {tol:g}", wall, duration / wall, _errors(res, ref))
        rows.append(row)
        if row.worst <= TARGET:
            row.note = "matched"
            break
    return rows


def measure() -> tuple[list[Row], dict]:
    from threadpoolctl import threadpool_limits

    from workbench.simulation.simulate import simulate

    with threadpool_limits(1):
        model, params, scenario = _setup()
        signals = scenario.inputs()
        duration = scenario.duration
        sim = lambda method, **kw: simulate(model, params, signals, method=method, rate=RATE, **kw)  # noqa: E731
        ref, ref_wall = _timed(lambda: sim("cvodes", rtol=1e-10, atol=1e-13))
        rows: list[Row] = []
        for method in ("cvodes", "idas"):
            rows += _matched(method, lambda tol, m=method: sim(m, rtol=tol), ref, duration)
        # Fixed step: compile once outside the timing (the compiled step is cached per model and step size).
        for h in FIXED_STEPS:
            sim("fixed", step=h, grid=np.linspace(0, 0.01, 11))
            res, wall = _timed(lambda h=h: sim("fixed", step=h))
            note = "compiled C" if res.stats.get("compiled") else "CasADi VM (no compiler)"
            rows.append(Row("fixed SDIRK2", f"h = {h * 1e3:g} ms", wall, duration / wall, _errors(res, ref), note))
        for method in ("scipy-lsoda", "scipy-bdf"):
            rows += _matched(method, lambda tol, m=method: sim(m, rtol=tol), ref, duration)
    info = {"ref_wall": ref_wall, "duration": duration, "nx": model.x.numel(), "nz": model.z.numel(),
            "nu": model.u.numel(), "np": model.p.numel()}
    return rows, info


def _best(rows, prefix) -> Row | None:
    ok = [r for r in rows if r.method.startswith(prefix) and r.worst <= TARGET]
    return max(ok, key=lambda r: r.rtf) if ok else None


def run() -> str:
    """The benchmark as a Markdown section."""
    import casadi
    import scipy

    rows, info = measure()
    lines = [
        "## Simulation: real-time factor at matched accuracy",
        "",
        f"Full two-actuator EHSA model ({info['nx']} states, {info['nz']} algebraic, {info['nu']} inputs, "
        f"{info['np']} parameters), bench sequence of {info['duration']:g} s, output at {RATE:g} Hz, one thread "
        f"(threadpoolctl), {platform.processor() or platform.machine()}, CasADi {casadi.__version__}, "
        f"scipy {scipy.__version__}. Reference: CVODES rtol 1e-10 ({info['ref_wall']:.1f} s). Error = max |x - "
        f"x_ref| / range(x_ref); target {TARGET:g} on rod position, p1, p2. Real-time factor = simulated s per "
        "wall s (model build and compilation excluded only for the fixed step, which is compiled once per model).",
        "",
        "| method | setting | wall [s] | real-time factor | err rod | err p1 | err p2 | note |",
        "|---|---|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        e = [f"{r.errors[s]:.1e}" if s in r.errors else "-" for s in SIGNALS]
        lines.append(f"| {r.method} | {r.setting} | {r.wall:.2f} | {r.rtf:.1f} | {' | '.join(e)} | {r.note} |")
    casadi_best = max(filter(None, [_best(rows, "cvodes"), _best(rows, "idas"), _best(rows, "fixed")]),
                      key=lambda r: r.rtf, default=None)
    scipy_best = max(filter(None, [_best(rows, "scipy")]), key=lambda r: r.rtf, default=None)
    lines.append("")
    if casadi_best and scipy_best:
        ratio = casadi_best.rtf / scipy_best.rtf
        lines.append(
            f"Best CasADi path at matched accuracy: **{casadi_best.method} ({casadi_best.setting}) "
            f"{casadi_best.rtf:.1f}x real time**; best scipy path: {scipy_best.method} ({scipy_best.setting}) "
            f"{scipy_best.rtf:.1f}x; ratio **{ratio:.1f}x** (target >= 4x; >= 20x real time: "
            f"{'met' if casadi_best.rtf >= 20 else 'missed'})."
        )
    else:
        lines.append("No CasADi or no scipy path met the accuracy target; see the table.")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(run())
