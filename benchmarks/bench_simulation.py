"""Benchmark: real-time factor of the EHSA simulation paths at matched accuracy, one core.

The full two-actuator model on the 60 s bench sequence sampled at 1 kHz, integrated by SUNDIALS IDA driven from C
on CasADi's generated residual and Jacobian (`workbench/simulation/ida.py`, method "ida"), CasADi CVODES (ODE
form) and IDAS (DAE) through `casadi.integrator`, the compiled fixed-step SDIRK2, and `scipy.integrate.solve_ivp`
LSODA and BDF calling the same model's right-hand side and Jacobian through CasADi Functions (`Function.buffer`).
Every run is compared with a tight-tolerance reference (IDAS, rtol 1e-9): the error is the maximum absolute
deviation over the run divided by the signal's range, on rod position and on the chamber pressures p1 and p2.

For each variable-step method and absolute-tolerance rule (`ATOL_RULES`: the default scalar one, and one per
state from the state's range, for IDAS and the scipy methods alike) rtol is tightened along a 1-2-5 ladder from
1e-4 until the error on the first 10 s is below half the accuracy target (`TARGET`); of the rules the one whose
calibration run took fewer steps is kept (tightened further while the whole sequence misses the target), and
its speed on the whole sequence is the one compared ("matched accuracy"). Every timed call produces the same
thing: x, z and the outputs on the 1 kHz grid (the ODE-form paths recover z there with the compiled rootfinder
their right-hand side contains; all evaluate the same compiled output function), and the section splits each
compared call's time into those parts. The fixed-step method has no tolerance: its accuracy at each step size is
stated next to its speed.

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
#: The rtol ladder of every variable-step method, loosest first (1-2-5 steps: a decade ladder can leave a method
#: up to 10x tighter than it needs).
TOLERANCES = (1e-4, 5e-5, 2e-5, 1e-5, 5e-6, 2e-6, 1e-6, 1e-7, 1e-8)
#: Absolute-tolerance rules, each calibrated for every method that supports it: "scalar" is the simulator's default
#: (rtol / 10 on the O(1)-scaled states); "per state" gives each state (and algebraic variable) rtol x its range
#: over the reference on the calibration window, at least 0.1 of the largest range (the states at rest), which is
#: how the error is measured (max |x - x_ref| / range). CasADi's CVODES interface has no per-state atol.
ATOL_RULES = ("scalar", "per state")
PER_STATE = ("ida", "idas", "scipy-bdf", "scipy-lsoda", "scipy-odeint")
#: The CasADi-model paths (the model's CasADi code integrated by SUNDIALS or the fixed step); the rest is scipy.
CASADI_PATHS = ("ida", "idas", "cvodes", "fixed")
RANGE_FLOOR = 0.1
#: (method, compiled?): scipy both on the model's own ODE form in CasADi's VM and on the compiled one CVODES uses.
VARIABLE_STEP = (("ida", True), ("idas", True), ("cvodes", True), ("scipy-bdf", False), ("scipy-lsoda", False),
                 ("scipy-bdf", True), ("scipy-lsoda", True), ("scipy-odeint", True))
#: The scipy paths the issue's speed target names (solve_ivp LSODA and BDF); odeint is measured alongside.
ISSUE_SCIPY = ("scipy-bdf", "scipy-lsoda")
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
    from workbench.model.ehsa import default_model
    from workbench.model.parameters import ParameterSet
    from workbench.simulation.scenarios import builtin_scenario, half_stroke

    params = ParameterSet.nominal()
    scenario = builtin_scenario("bench-sequence", duration, half_stroke=half_stroke(params))
    return default_model(), params, scenario


def _simulator(model, params):
    from workbench.simulation.simulate import simulate

    def sim(signals, method, **kw):
        return simulate(model, params, signals, method=method, rate=RATE, **kw)

    return sim


def _ranges(model, ref) -> np.ndarray:
    """Range of every integrated (scaled) state and algebraic variable over `ref`, floored at RANGE_FLOOR of the
    largest (states that stay at rest)."""
    scales = np.asarray(model.state_scales, dtype=float).ravel()
    r = np.array([np.ptp(ref.states[n]) for n in model.state_names]) / scales
    r = np.concatenate([r, [np.ptp(ref.algebraic[n]) for n in model.alg_names]])
    return np.maximum(r, RANGE_FLOOR * r.max())


def _atol(rule: str, tol: float, ranges: np.ndarray):
    return None if rule == "scalar" else tol * ranges


def _calibrate(sim, window, ranges) -> tuple[dict, float]:
    """For each variable-step method and atol rule, the loosest rtol meeting TARGET / 2 on the window; of a
    method's rules the one that took fewer steps there (IDAS's step count, scipy's right-hand-side calls: counts,
    not the CPU time of one call, which the other jobs on this machine make vary by +-20 %). Also the reference's
    own error (IDAS vs CVODES, both at the reference tolerance) on the window."""
    ref = sim(window, REFERENCE[0], rtol=REFERENCE[1], atol=REFERENCE[1] * 1e-3)
    check = sim(window, "cvodes", rtol=REFERENCE[1], atol=REFERENCE[1] * 1e-3)
    chosen = {}
    for method, compiled in VARIABLE_STEP:
        found = []  # (steps on the window, rtol, rule)
        for rule in ATOL_RULES if method in PER_STATE else ATOL_RULES[:1]:
            for tol in TOLERANCES:
                try:
                    res = sim(window, method, rtol=tol, atol=_atol(rule, tol, ranges), compile_c=compiled)
                except Exception:  # a failed loose run: tighten
                    continue
                if max(_errors(res, ref).values()) <= TARGET / 2:
                    found.append((res.stats.get("nsteps", res.stats.get("nfev", 0)), tol, rule))
                    break
        chosen[method, compiled] = min(found)[1:] if found else (TOLERANCES[-1], ATOL_RULES[0])
    return chosen, max(_errors(check, ref).values())


def measure(duration: float | None = None) -> tuple[list[Row], dict]:
    from threadpoolctl import threadpool_limits

    duration = float(os.environ.get("EHSA_BENCH_DURATION", "60")) if duration is None else duration
    # scipy (and its own OpenBLAS) loaded before the limit: threadpoolctl limits only the libraries loaded when
    # the context is entered (a lazily imported scipy kept 2 BLAS threads, measured).
    import scipy.integrate  # noqa: F401
    import scipy.linalg  # noqa: F401

    load_start = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    with threadpool_limits(1):
        model, params, scenario = _setup(duration)
        sim = _simulator(model, params)
        window = scenario.with_duration(min(CALIBRATION_WINDOW, duration)).inputs()
        ranges = _ranges(model, sim(window, REFERENCE[0], rtol=REFERENCE[1], atol=REFERENCE[1] * 1e-3))
        tolerances, ref_self_error = _calibrate(sim, window, ranges)
        signals = scenario.inputs()
        ref, ref_wall, ref_cpu, _ = _timed(lambda: sim(signals, REFERENCE[0], rtol=REFERENCE[1],
                                                    atol=REFERENCE[1] * 1e-3))
        rows: list[Row] = []
        for method, compiled in VARIABLE_STEP:
            tol, rule = tolerances[method, compiled]

            def run(tol=tol, rule=rule, method=method, compiled=compiled):
                return sim(signals, method, rtol=tol, atol=_atol(rule, tol, ranges), compile_c=compiled)

            res, wall, cpu, cpus = _timed(run, REPEATS)
            while max(_errors(res, ref).values()) > TARGET and tol > TOLERANCES[-1]:
                # the window under-estimated the error on the whole sequence: tighter, one step at a time
                tol = TOLERANCES[TOLERANCES.index(tol) + 1]
                res, wall, cpu, cpus = _timed(partial(run, tol), REPEATS)
            note = ("compiled C" if res.stats.get("compiled") else "CasADi VM") + (
                f", {res.stats['nsteps']} steps" if "nsteps" in res.stats else "")
            if res.stats.get("engine") == "sundials-ida":
                note = f"SUNDIALS IDA from C on CasADi's C code, {res.stats['nsteps']} steps"
            label = f"{method} (compiled RHS)" if method.startswith("scipy") and compiled else method
            rows.append(Row(label, f"rtol {tol:g}, atol {rule}", wall, cpu, duration, _errors(res, ref), note,
                            dict(res.stats), cpus))
        idas_profile = _idas_profile(sim, signals, rows, duration, ranges)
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
            "load": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"), "load_start": load_start,
            "idas": idas_profile}
    return rows, info


def _idas_profile(sim, signals, rows, duration: float, ranges: np.ndarray) -> dict:
    """Where the IDAS run's time goes: its solver statistics, and the same run with 100x fewer output points
    (does IDAS stop at every output time?)."""
    row = next((r for r in rows if r.method == "idas"), None)
    if row is None:
        return {}
    tol = row.stats["rtol"]
    atol = _atol("per state" if row.stats.get("atol_per_state") else "scalar", tol, ranges)
    grid = np.linspace(0.0, duration, int(duration * RATE / 100) + 1)
    coarse, _, cpu, _ = _timed(lambda: sim(signals, "idas", rtol=tol, atol=atol, grid=grid), REPEATS)
    st = row.stats
    return {"cpu": row.cpu, "steps": st.get("nsteps"), "residuals": st.get("nfevals"),
            "jacobians": st.get("n_call_jacF"), "t_residual": st.get("t_proc_daeF", float("nan")),
            "t_jacobian": st.get("t_proc_jacF", float("nan")), "error_test_failures": st.get("netfails"),
            "outputs": int(duration * RATE), "coarse_outputs": int(duration * RATE / 100),
            "coarse_steps": coarse.stats.get("nsteps"), "coarse_cpu": cpu}


def _best(rows, methods) -> Row | None:
    """The fastest row on target among those whose method's first word is one of `methods`."""
    ok = [r for r in rows if r.method.split()[0] in methods and r.worst <= TARGET]
    return max(ok, key=lambda r: r.rtf) if ok else None


def _split(row: Row) -> str:
    """The call's wall time in parts: build (integrator construction), integration, z recovery, outputs."""
    st = row.stats
    parts = {"build": st.get("build_time_s", 0.0), "integration": st.get("integration_time_s", float("nan")),
             "z on the grid": st.get("z_time_s", 0.0), "outputs": st.get("output_time_s", float("nan"))}
    rest = row.wall - sum(v for v in parts.values() if v == v)
    return ", ".join(f"{k} {v:.2f}" for k, v in parts.items()) + f", the rest {rest:.2f} (of {row.wall:.2f})"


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
        f"load average {info['load_start']:.1f} at the start and {info['load']:.1f} at the end (2 CPUs, shared "
        f"with other jobs). Reference: {REFERENCE[0].upper()} rtol {REFERENCE[1]:g} "
        f"({info['ref_cpu']:.0f} s CPU; it differs from CVODES at the same tolerance by "
        f"{info['ref_self_error']:.1e} on the first {CALIBRATION_WINDOW:g} s). Error = max |x - x_ref| / "
        f"range(x_ref); target {TARGET:g} on rod position, p1, p2. Each variable-step method runs at the "
        f"loosest rtol of {TOLERANCES[0]:g}, {TOLERANCES[1]:g} ... {TOLERANCES[-1]:g} that met {TARGET / 2:g} on "
        f"the first {CALIBRATION_WINDOW:g} s, for each atol rule (scalar: rtol / 10 on the O(1)-scaled states; "
        "per state: rtol x the state's range on that window in the reference, at least "
        f"{RANGE_FLOOR:g} of the largest; IDAS and the scipy methods, the same rule for both; CVODES scalar "
        "only), the rule that took fewer steps there (tightened further while the whole sequence missed the "
        "target). Real-time factor (RTF) = simulated s per CPU s of "
        "the whole call (`time.process_time`, which the other jobs on this shared machine inflate less than wall "
        f"time): integration, recovering z on the output grid where the method does not integrate it, and the "
        f"outputs on the grid, the best of {REPEATS} identical calls for every method. C code generation (IDAS "
        "and CVODES residuals and Jacobians, the z recovery, the outputs, each fixed step) happens once "
        "per process, in the calibration runs, and is not timed; scipy calls, through `Function.buffer`, either "
        "the model's own ODE form in CasADi's virtual machine or the compiled one CVODES uses, and then recovers "
        "z by the same compiled rootfinder that ODE form contains (the VM rows: the model's own rootfinder in the "
        "VM); every path evaluates the outputs by the same compiled output function.",
        "",
        "| method | setting | CPU [s] | RTF (CPU) | RTF (wall) | err rod | err p1 | err p2 | note |",
        "|---|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        e = [f"{r.errors[s]:.1e}" if s in r.errors else "-" for s in SIGNALS]
        flag = "" if r.worst <= TARGET else " (above target)"
        lines.append(f"| {r.method} | {r.setting} | {r.cpu:.1f} | {r.rtf:.1f} | {r.rtf_wall:.1f} | "
                     f"{' | '.join(e)} | {r.note}{flag} |")
    casadi_best = _best(rows, CASADI_PATHS)
    wrapper_best = _best(rows, ("idas", "cvodes"))  # through casadi.integrator
    scipy_vm = _best([r for r in rows if "compiled" not in r.method], ISSUE_SCIPY)
    scipy_c = _best([r for r in rows if "compiled" in r.method], ISSUE_SCIPY)
    odeint = _best(rows, ("scipy-odeint",))
    lines.append("")
    if casadi_best:
        lines.append(f"- Best CasADi-model path at matched accuracy: **{casadi_best.method} "
                     f"({casadi_best.setting}) {casadi_best.rtf:.1f}x real time** (target >= 20x: "
                     f"{'met' if casadi_best.rtf >= 20 else 'missed'}).")
    if wrapper_best and scipy_c and wrapper_best is not casadi_best:
        lines.append(f"- Through `casadi.integrator` alone the best is {wrapper_best.method} "
                     f"({wrapper_best.setting}) {wrapper_best.rtf:.1f}x real time, "
                     f"{wrapper_best.rtf / scipy_c.rtf:.1f}x the best compiled scipy path.")
    for label, other in (("the model's ODE form in CasADi's VM", scipy_vm),
                         ("the compiled ODE form (same C code as CVODES)", scipy_c)):
        if casadi_best and other:
            ratio = casadi_best.rtf / other.rtf
            spread = ""
            if casadi_best.cpus and other.cpus:  # worst and best pairing of the repeated calls
                low, high = min(other.cpus) / max(casadi_best.cpus), max(other.cpus) / min(casadi_best.cpus)
                spread = f"; {low:.1f}x-{high:.1f}x over all pairs of the {len(other.cpus)} timed calls"
            lines.append(f"- Best scipy path on {label}: {other.method} ({other.setting}) {other.rtf:.1f}x real "
                         f"time; CasADi/scipy **{ratio:.1f}x** (target >= 4x: "
                         f"{'met' if ratio >= 4 else 'missed'}{spread}).")
    scipy_best = max(filter(None, [scipy_vm, scipy_c]), key=lambda r: r.rtf, default=None)
    if casadi_best and scipy_best:
        ratio = casadi_best.rtf / scipy_best.rtf
        verdict = "met" if ratio >= 4 and casadi_best.rtf >= 20 else "missed"
        lines.append(f"- **Issue 3 speed target: {verdict}.** Best CasADi-model path / best scipy path at matched "
                     f"accuracy = {ratio:.1f}x (needs >= 4x), best CasADi path {casadi_best.rtf:.1f}x real time "
                     "(needs >= 20x).")
    if casadi_best and odeint:
        lines.append(f"- Outside the issue's comparison (which names `solve_ivp` LSODA and BDF): LSODA through "
                     f"`scipy.integrate.odeint` on the compiled ODE form, {odeint.setting}, {odeint.rtf:.1f}x "
                     f"real time (less Python per call than `solve_ivp`); {casadi_best.method} is "
                     f"{casadi_best.rtf / odeint.rtf:.1f}x faster than that.")
    if casadi_best and scipy_c:
        lines.append("- Where the wall time of the two compared calls goes (s; the same parts for both): "
                     + "; ".join(f"{r.method}: {_split(r)}" for r in (casadi_best, scipy_c)) + ".")
    if not casadi_best or not (scipy_vm or scipy_c):
        lines.append("No CasADi or no scipy path met the accuracy target; see the table.")
    direct, wrapped = (next((r for r in rows if r.method == m), None) for m in ("ida", "idas"))
    if direct and wrapped and direct.stats.get("nsteps") and wrapped.stats.get("nsteps"):
        d, w = direct.stats, wrapped.stats
        per_step = [1e6 * r.stats["integration_time_s"] / r.stats["nsteps"] for r in (direct, wrapped)]
        lines.append(
            f"- The direct IDA path against CasADi's IDAS, the same method at the same tolerance: {d['nsteps']} "
            f"vs {w['nsteps']} steps, {d['nfevals']} vs {w['nfevals']} residual evaluations, {d['njevals']} vs "
            f"{w['n_call_jacF']} Jacobians; integration {per_step[0]:.1f} vs {per_step[1]:.1f} us per step "
            "(wall). The difference is CasADi's integrator wrapper around each residual call (an MX function, two "
            "`clock()` system calls, an interrupt check) and its linear-solver interface; the direct path calls "
            "the same generated residual (with common subexpressions merged) and a dense LU from C.")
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
            "integration on this VM, unconditionally (`OracleFunction::calc_function` in CasADi 3.8: no option "
            "turns it off); compiling the input spline into the residual, a dense or sparse LU instead "
            "of QR, max_order, suppress_algebraic, nonlin_conv_coeff, step0 and max_step_size changed nothing "
            "measurable, the Krylov Newton schemes (GMRES, BiCGStab, TFQMR, preconditioned by the direct "
            "factorisation) took fewer steps but 1.5-2.7x more CPU at every rtol of 1e-4 ... 1e-5, cj_scaling "
            "off changed nothing, and loosening the absolute tolerance of any one group of "
            "states saved at most ~10 % of the steps; per-state absolute tolerances (the 'per state' rule "
            "above, offered to IDAS and scipy alike) cut IDAS's steps by 13 % at rtol 1e-5 on a 20 s trial "
            "(21075 -> 18294); which rule each method runs with is in the table.")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(run())
