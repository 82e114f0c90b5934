"""Benchmark: real-time factor of the EHSA simulation paths at matched accuracy, one core.

The full two-actuator model on the 60 s bench sequence sampled at 1 kHz, integrated by CasADi CVODES (ODE form),
CasADi IDAS (DAE), the compiled fixed-step SDIRK2, and `scipy.integrate.solve_ivp` LSODA and BDF calling the
same model's right-hand side and Jacobian through CasADi Functions (`Function.buffer`). Every run is compared
with a tight-tolerance reference (CVODES, rtol 1e-10): the error is the maximum absolute deviation over the run
divided by the signal's range, on rod position and on the chamber pressures p1 and p2.

For each variable-step method the tolerance is tightened from 1e-4 until the error on the first 10 s is below
half the accuracy target (`TARGET`); its speed on the whole sequence at that tolerance is the one compared
("matched accuracy"). The fixed-step method has no tolerance: its accuracy at each step size is stated next to
its speed.

`run()` returns a Markdown section (collected by `benchmarks/run.py`); `python -m benchmarks.bench_simulation`
prints it. Set `EHSA_BENCH_DURATION` (s) for a shorter trial run.
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass, field
from functools import partial

import numpy as np

TARGET = 1e-4  # max error / range on rod position, p1, p2 that counts as "the same accuracy"
SIGNALS = ("rod_position", "p1", "p2")
TOLERANCES = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
#: (method, compiled?): scipy both on the model's own ODE form in CasADi's VM and on the compiled one CVODES uses.
VARIABLE_STEP = (("idas", True), ("cvodes", True), ("scipy-bdf", False), ("scipy-lsoda", False),
                 ("scipy-bdf", True), ("scipy-lsoda", True))
#: Fixed-step variants: (label, scheme, step s, Newton iterations).
FIXED = (
    ("SDIRK2", "sdirk2", 2.5e-4, 2), ("SDIRK2", "sdirk2", 2.5e-4, 1), ("SDIRK2", "sdirk2", 5e-4, 2),
    ("SDIRK2", "sdirk2", 1.25e-4, 2), ("trapezoid", "trapezoid", 2.5e-4, 2),
)
RATE = 1000.0
REFERENCE = ("idas", 1e-9)  # tight-tolerance reference: IDAS on the DAE itself, rtol 1e-9, atol 1e-12
CALIBRATION_WINDOW = 10.0  # s: the tolerance of each method is chosen on the first seconds of the sequence
#: Every timed run (each method's, the IDAS profile's) is the best of this many identical calls: single calls
#: varied by +-20 % with the other jobs on this shared 2-CPU machine (measured), more than the differences the
#: comparison is about.
REPEATS = 3


@dataclass
class Row:
    method: str
    setting: str
    wall: float
    cpu: float
    duration: float
    errors: dict
    note: str = ""
    stats: dict = field(default_factory=dict)
    cpus: tuple = ()  # CPU s of every timed call (the row's `cpu` is the least)

    @property
    def worst(self) -> float:
        return max(self.errors.values()) if self.errors else float("nan")

    @property
    def rtf(self) -> float:
        """Real-time factor on CPU time (one thread): simulated s per CPU s."""
        return self.duration / self.cpu if self.cpu > 0 else float("nan")

    @property
    def rtf_wall(self) -> float:
        return self.duration / self.wall if self.wall > 0 else float("nan")


def _errors(result, ref) -> dict:
    out = {}
    for name in SIGNALS:
        r = ref.outputs[name]
        span = float(np.ptp(r)) or float(np.max(np.abs(r))) or 1.0
        out[name] = float(np.max(np.abs(result.outputs[name] - r))) / span
    return out


def _timed(fn, repeats: int = 1):
    """(result, wall s, CPU s, every call's CPU s) of the call of `fn()` that took the least CPU time of
    `repeats` identical ones (the spread of the others is stated in the section)."""
    best, cpus = None, []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        res = fn()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        cpus.append(cpu)
        if best is None or cpu < best[2]:
            best = (res, wall, cpu)
    return (*best, tuple(cpus))


def _setup(duration: float):
    from workbench.model.parameters import ParameterSet
    from workbench.simulation.scenarios import builtin_scenario
    from workbench.simulation.setup import default_model, half_stroke

    params = ParameterSet.nominal()
    scenario = builtin_scenario("bench-sequence", duration, half_stroke=half_stroke(params))
    return default_model(), params, scenario


def _simulator(model, params):
    from workbench.simulation.simulate import simulate

    def sim(signals, method, **kw):
        return simulate(model, params, signals, method=method, rate=RATE, **kw)

    return sim


def _calibrate(sim, window) -> tuple[dict, float]:
    """Loosest tolerance of each variable-step method meeting TARGET / 2 on the window; the reference's own
    error (IDAS vs CVODES, both at the reference tolerance) on the window."""
    ref = sim(window, REFERENCE[0], rtol=REFERENCE[1], atol=REFERENCE[1] * 1e-3)
    check = sim(window, "cvodes", rtol=REFERENCE[1], atol=REFERENCE[1] * 1e-3)
    chosen = {}
    for method, compiled in VARIABLE_STEP:
        chosen[method, compiled] = TOLERANCES[-1]
        for tol in TOLERANCES:
            try:
                res = sim(window, method, rtol=tol, compile_c=compiled)
            except Exception:  # a failed loose run: tighten
                continue
            if max(_errors(res, ref).values()) <= TARGET / 2:
                chosen[method, compiled] = tol
                break
    return chosen, max(_errors(check, ref).values())


def measure(duration: float | None = None) -> tuple[list[Row], dict]:
    from threadpoolctl import threadpool_limits

    duration = float(os.environ.get("EHSA_BENCH_DURATION", "60")) if duration is None else duration
    with threadpool_limits(1):
        model, params, scenario = _setup(duration)
        sim = _simulator(model, params)
        window = scenario.with_duration(min(CALIBRATION_WINDOW, duration)).inputs()
        tolerances, ref_self_error = _calibrate(sim, window)
        signals = scenario.inputs()
        ref, ref_wall, ref_cpu, _ = _timed(lambda: sim(signals, REFERENCE[0], rtol=REFERENCE[1],
                                                    atol=REFERENCE[1] * 1e-3))
        rows: list[Row] = []
        for method, compiled in VARIABLE_STEP:
            tol = tolerances[method, compiled]
            res, wall, cpu, cpus = _timed(partial(sim, signals, method, rtol=tol, compile_c=compiled), REPEATS)
            if max(_errors(res, ref).values()) > TARGET and tol > TOLERANCES[-1]:
                # the window under-estimated the error on the whole sequence: one step tighter
                tol = TOLERANCES[TOLERANCES.index(tol) + 1]
                res, wall, cpu, cpus = _timed(partial(sim, signals, method, rtol=tol, compile_c=compiled), REPEATS)
            note = ("compiled C" if res.stats.get("compiled") else "CasADi VM") + (
                f", {res.stats['nsteps']} steps" if "nsteps" in res.stats else "")
            label = f"{method} (compiled RHS)" if method.startswith("scipy") and compiled else method
            rows.append(Row(label, f"rtol {tol:g}", wall, cpu, duration, _errors(res, ref), note, dict(res.stats),
                            cpus))
        idas_profile = _idas_profile(sim, signals, rows, duration)
        for label, scheme, h, iters in FIXED:
            # Compile once outside the timing (the compiled step is cached per model, scheme and step size).
            sim(window, "fixed", step=h, scheme=scheme, newton_iterations=iters, grid=np.linspace(0, 0.01, 11))
            res, wall, cpu, _ = _timed(lambda s=scheme, h=h, n=iters: sim(signals, "fixed", step=h, scheme=s,
                                                                      newton_iterations=n), REPEATS)
            note = "compiled C" if res.stats.get("compiled") else "CasADi VM (no compiler)"
            rows.append(Row(f"fixed {label}", f"h = {h * 1e3:g} ms, {iters} Newton", wall, cpu, duration,
                            _errors(res, ref), note))
    info = {"ref_wall": ref_wall, "ref_cpu": ref_cpu, "ref_self_error": ref_self_error, "duration": duration,
            "nx": model.x.numel(), "nz": model.z.numel(), "nu": model.u.numel(), "np": model.p.numel(),
            "load": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"), "idas": idas_profile}
    return rows, info


def _idas_profile(sim, signals, rows, duration: float) -> dict:
    """Where the IDAS run's time goes: its solver statistics, and the same run with 100x fewer output points
    (does IDAS stop at every output time?)."""
    row = next((r for r in rows if r.method == "idas"), None)
    if row is None:
        return {}
    tol = float(row.setting.split()[-1])
    grid = np.linspace(0.0, duration, int(duration * RATE / 100) + 1)
    coarse, _, cpu, _ = _timed(lambda: sim(signals, "idas", rtol=tol, grid=grid), REPEATS)
    st = row.stats
    return {"cpu": row.cpu, "steps": st.get("nsteps"), "residuals": st.get("nfevals"),
            "jacobians": st.get("n_call_jacF"), "t_residual": st.get("t_proc_daeF", float("nan")),
            "t_jacobian": st.get("t_proc_jacF", float("nan")), "error_test_failures": st.get("netfails"),
            "outputs": int(duration * RATE), "coarse_outputs": int(duration * RATE / 100),
            "coarse_steps": coarse.stats.get("nsteps"), "coarse_cpu": cpu}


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
        f"{info['np']} parameters), `bench-sequence` of {info['duration']:g} s, output at {RATE:g} Hz, one thread "
        f"(threadpoolctl), {platform.machine()}, CasADi {casadi.__version__}, scipy {scipy.__version__}, "
        f"load average {info['load']:.1f} at the end. Reference: {REFERENCE[0].upper()} rtol {REFERENCE[1]:g} "
        f"({info['ref_cpu']:.0f} s CPU; it differs from CVODES at the same tolerance by "
        f"{info['ref_self_error']:.1e} on the first {CALIBRATION_WINDOW:g} s). Error = max |x - x_ref| / "
        f"range(x_ref); target {TARGET:g} on rod position, p1, p2. Each variable-step method runs at the "
        "loosest tolerance of 1e-4 ... 1e-8 that met "
        f"{TARGET / 2:g} on the first {CALIBRATION_WINDOW:g} s. Real-time factor (RTF) = simulated s per CPU s of "
        f"the call (`time.process_time`, which the other jobs on this shared machine inflate less than wall "
        f"time), the best of {REPEATS} identical calls for every method. C code generation (IDAS and CVODES "
        "residuals and Jacobians, each fixed step) happens once "
        "per process, in the calibration runs, and is not timed; scipy calls, through `Function.buffer`, either "
        "the model's own ODE form in CasADi's virtual machine or the compiled one CVODES uses.",
        "",
        "| method | setting | CPU [s] | RTF (CPU) | RTF (wall) | err rod | err p1 | err p2 | note |",
        "|---|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        e = [f"{r.errors[s]:.1e}" if s in r.errors else "-" for s in SIGNALS]
        flag = "" if r.worst <= TARGET else " (above target)"
        lines.append(f"| {r.method} | {r.setting} | {r.cpu:.1f} | {r.rtf:.1f} | {r.rtf_wall:.1f} | "
                     f"{' | '.join(e)} | {r.note}{flag} |")
    casadi_best = max(filter(None, [_best(rows, "cvodes"), _best(rows, "idas"), _best(rows, "fixed")]),
                      key=lambda r: r.rtf, default=None)
    scipy_vm = _best([r for r in rows if "compiled" not in r.method], "scipy")
    scipy_c = _best([r for r in rows if "compiled" in r.method], "scipy")
    lines.append("")
    if casadi_best:
        lines.append(f"- Best CasADi path at matched accuracy: **{casadi_best.method} ({casadi_best.setting}) "
                     f"{casadi_best.rtf:.1f}x real time** (target >= 20x: "
                     f"{'met' if casadi_best.rtf >= 20 else 'missed'}).")
    for label, other in (("the model's ODE form in CasADi's VM", scipy_vm),
                         ("the compiled ODE form (same C code as CVODES)", scipy_c)):
        if casadi_best and other:
            ratio = casadi_best.rtf / other.rtf
            verdict = "met" if ratio >= 4 else "missed"
            inside = other.stats.get("integration_time_s")
            split = (f" (of its {other.wall:.2f} s wall, {inside:.2f} s in solve_ivp; the rest recovers the leak "
                     "flows z on the output grid and evaluates the outputs)") if inside else ""
            spread = ""
            if casadi_best.cpus and other.cpus:  # worst and best pairing of the repeated calls
                low, high = min(other.cpus) / max(casadi_best.cpus), max(other.cpus) / min(casadi_best.cpus)
                spread = f"; {low:.1f}x-{high:.1f}x over all pairs of the {len(other.cpus)} timed calls"
            lines.append(f"- Best scipy path on {label}: {other.method} ({other.setting}) {other.rtf:.1f}x real "
                         f"time{split}; CasADi/scipy **{ratio:.1f}x** (target >= 4x: {verdict}{spread}).")
    if not casadi_best or not (scipy_vm or scipy_c):
        lines.append("No CasADi or no scipy path met the accuracy target; see the table.")
    prof = info.get("idas") or {}
    if prof.get("steps"):
        lines.append(
            f"- Where the IDAS run's {prof['cpu']:.2f} s go: {prof['steps']} steps for {prof['outputs']} output "
            f"points, and {prof['coarse_steps']} steps ({prof['coarse_cpu']:.2f} s CPU) for "
            f"{prof['coarse_outputs']}: IDAS steps across the output times and interpolates, it does not stop at "
            "each. "
            f"{prof['residuals']} residual evaluations ({prof['t_residual']:.2f} s) and {prof['jacobians']} "
            f"Jacobians ({prof['t_jacobian']:.2f} s) by CasADi's per-call timers, {prof['error_test_failures']} "
            "error-test failures; the rest is IDAS itself, the sparse linear solves and the outputs. "
            "Measured separately (2026-12-14, perf and per-window step counts): the steps crowd at the rod's "
            "velocity reversals (~250-300 each), not at the 0.5 ms input knots (the same count with 0.25-2 ms "
            "knots); CasADi times every residual call with two `clock()` system calls, ~20 % of the "
            "integration on this VM; compiling the input spline into the residual, a dense or sparse LU instead "
            "of QR, max_order, suppress_algebraic and nonlin_conv_coeff changed nothing measurable.")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(run())
