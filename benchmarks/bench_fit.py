"""Benchmark: calibration wall time on one core, and the same problem solved the textbook way.

1. **Reference fit**: `Calibrator` with its documented defaults on the shipped reference campaign (12 runs at
   85-100 % supply x 0/30/60 % load; one held out, leakage runs excluded), threads = 1. Target <= 120 s.
2. **Same problem, two ways** (both in this run): the closed-loop least-squares problem on two reference runs
   (1.5 s windows from the hold at zero, the first 0.5 s not compared, outputs at 100 Hz through the bench's
   anti-alias filter, three parameters, the shared sensor offsets and rod-LVDT gain as nuisances; small so that
   the finite-difference solver finishes in minutes), solved by
   - ours: Levenberg-Marquardt over the compiled fixed-step simulator with exact (AD) sensitivities, then
     one Gauss-Newton correction on IDAS residuals (`identification.stages.solve_pass`, `accurate_refinement`);
   - `scipy.optimize.least_squares` (trf) over `scipy.integrate.solve_ivp` simulations of the same model with
     finite-difference Jacobians ("2-point"), the textbook way done competently: LSODA at rtol 1e-6 (its error
     against a Radau rtol 1e-10 reference is measured in the run next to our IDAS's at rtol 1e-7), the
     right-hand side one SX CasADi Function (leak flow by the model's unrolled Newton iteration) compiled to C
     like ours' fixed step, with its state Jacobian, called through `Function.buffer`, inputs first-order hold
     as in ours, a finite-difference step above the integration noise (with scipy's default relative step,
     1.5e-8, the columns are mostly integration noise; the run measures the column error by step), `x_scale`
     from the unknowns' typical magnitudes and a `max_nfev` cap so that it always finishes (the section says
     when it stopped on the cap);
   and the ratio of wall times (target >= 20x) and the agreement of the two optima (in tolerances and in units
   of our 95 % half-widths) are stated, with the checks behind the baseline's settings (integration error of
   both against Radau, finite-difference column error by step).
3. **How the ratio scales**: the same runs and windows with the model's default parameter set (each
   finite-difference Jacobian costs one simulation per parameter and run; ours propagates its forward
   sensitivities along one simulation).
4. **The reference fit's own problem**: the baseline solves the least-squares problem of the reference fit's
   final estimate (`Calibrator.problem_`: all fitted runs and windows, the default parameters, its residual
   scales and starts) from nominal, and its wall time is compared with the whole reference fit of item 1
   (~20 minutes of the baseline).

`run()` returns a Markdown section; `python -m benchmarks.bench_fit` prints it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).resolve().parent.parent / "bench_data" / "reference"
HOLDOUT = "run_07_s095_l30_q0p00"
SMALL_RUNS = ("run_01_s085_l30_q0p00", "run_11_s100_l60_q0p00")
SMALL_PARAMS = ("valve_discharge_coefficient", "bulk_modulus_ref", "h_leak")
WINDOW_S = 1.5
RATE_HZ = 100.0
TARGET_S = 120.0
TARGET_RATIO = 20.0
#: the textbook baseline: integrator and tolerances of solve_ivp (ours: IDAS rtol 1e-7, atol 1e-8 on the
#: model's scaled states), Newton iterations of the leak flow unrolled in its right-hand side
SCIPY_METHOD = "LSODA"
SCIPY_RTOL = 1e-6
ATOL = 1e-8
NEWTON_STEPS = 8
DIFF_STEP = 1e-2
MAX_NFEV = 80  # scipy's own default, 100 x unknowns, could take an hour here
FTOL = 1e-8  # relative: ~1e-4 of the cost here, ours' absolute cost tolerance
XTOL = 1e-5  # as ours
GAIN_SCALE = 1e-2  # typical sensor gain error (dimensionless), for x_scale
REFERENCE_RTOL = 1e-10  # Radau, for the accuracy of both integrators
LOG: list[str] = []  # messages of our stage functions during the comparisons
FD_STEPS = (np.sqrt(np.finfo(float).eps), 1e-4, 1e-3, 1e-2)  # scipy's default relative step first


def _clock() -> np.ndarray:
    """(wall, CPU) seconds: CPU time too, which the other jobs on a shared machine inflate less than wall time."""
    return np.array([time.perf_counter(), time.process_time()])


def _reference_fit() -> tuple[np.ndarray, object]:
    from identification.calibrator import Calibrator
    from identification.data import read_runs

    runs = read_runs([str(p) for p in sorted(REFERENCE.glob("run_*.parquet"))])
    t0 = _clock()
    cal = Calibrator(holdout=[HOLDOUT], threads=1).fit(runs)
    return _clock() - t0, cal


def _small_problem(names: tuple[str, ...] = SMALL_RUNS, window: float = WINDOW_S,
                   params: tuple[str, ...] = SMALL_PARAMS):
    from identification.data import read_runs
    from identification.problem import MultiExperimentProblem, parameter_space
    from identification.simulator import full_dae
    from identification.stages import default_stages, experiments
    from workbench.model import ModelConfig, ParameterSet, build_model

    model = build_model(ModelConfig(standby=False, load="bench"))
    table = ParameterSet.nominal()
    runs = read_runs([str(REFERENCE / f"{name}.parquet") for name in names])
    ctx = _context(model, table, runs)
    stage = default_stages(model)[-1]
    dae = full_dae(model, stage.outputs)
    exps = experiments(dae, runs, ctx, window)
    space = parameter_space(table, params)
    scales = np.array([np.std(e.Y, axis=0) for e in exps]).mean(axis=0) * 0.01
    # as in a pass of `fit_stage`: the runs start from the equilibrium of the pass's starting point (nominal)
    prob = MultiExperimentProblem(dae, exps, space, table.values, method="fixed", nuisance="shared",
                                  scales=scales, options=ctx.options, compile=True, start_at=table.values)
    return model, table, ctx, dae, exps, space, prob


def _context(model, table, runs):
    from identification import Calibrator, WindowSpec

    # the log keeps what the accurate refinement reports (e.g. an IDAS retry at a looser tolerance); every run's
    # window from the hold at zero (no stagger)
    cal = Calibrator(model=model, table=table, window=WindowSpec(rate_hz=RATE_HZ, stagger=False), log=LOG.append)
    return cal.stage_context(runs)[0]


def _ours(ctx, prob):
    from identification.stages import accurate_refinement, solve_pass

    t0 = _clock()
    res = solve_pass(prob, prob.initial_guess())
    acc, res = accurate_refinement(prob, res, ctx)
    return _clock() - t0, res, acc


class _ScipyRHS:
    """dx/dt(t, x) and its state Jacobian for `solve_ivp` on one experiment.

    One SX Function of the stage DAE with the leak flow z eliminated by the model's unrolled Newton iteration
    (`solve_alg_unrolled`, the SX form of the model's `ode_form`), evaluated through `Function.buffer` (no DM
    round trip per call); with `compiled`, as C code (when a compiler is present), as ours' fixed step is. The
    inputs are first-order hold between samples, as in ours, interpolated by one vectorised expression per call.
    """

    def __init__(self, model, dae, compiled: bool = False):
        import casadi as ca

        z = model.solve_alg_unrolled(NEWTON_STEPS) if dae.nz else ca.SX(0, 1)
        ode = ca.substitute(dae.ode, dae.z, z) if dae.nz else dae.ode
        self.y = ca.Function("y", [dae.x, dae.u, dae.p], [ca.substitute(dae.y, dae.z, z) if dae.nz else dae.y])
        nx, nu, npar = dae.nx, dae.u.shape[0], dae.p.shape[0]
        self._x, self._u, self._p = np.zeros(nx), np.zeros(nu), np.zeros(npar)
        self._f, self._j = np.zeros(nx), np.zeros((nx, nx), order="F")
        fns = [ca.Function("f", [dae.x, dae.u, dae.p], [ode]),
               ca.Function("j", [dae.x, dae.u, dae.p], [ca.densify(ca.jacobian(ode, dae.x))])]
        self.compiled = False
        if compiled:
            from workbench.simulation.compile import compile_functions

            fns, self.compiled = compile_functions(fns)
        self._fns, self._calls = fns, []  # the buffers point into the Functions: keep them alive
        for fn, out in zip(fns, (self._f, self._j), strict=True):
            buf, trigger = fn.buffer()
            for i, arg in enumerate((self._x, self._u, self._p)):
                buf.set_arg(i, memoryview(arg))
            buf.set_res(0, memoryview(out.reshape(-1, order="F")))
            self._calls.append((buf, trigger))
        self.nfev = self.njev = 0

    def bind(self, U: np.ndarray, dt: float, p: np.ndarray) -> None:
        self._U, self._dU, self._dt = U, np.diff(U, axis=0), dt
        self._p[:] = p

    def _set(self, t: float, x: np.ndarray) -> None:
        s = t / self._dt
        k = min(max(int(s), 0), len(self._dU) - 1)
        self._u[:] = self._U[k] + (s - k) * self._dU[k]
        self._x[:] = x

    def fun(self, t: float, x: np.ndarray) -> np.ndarray:
        self._set(t, x)
        self._calls[0][1]()
        self.nfev += 1
        return self._f.copy()

    def jac(self, t: float, x: np.ndarray) -> np.ndarray:
        self._set(t, x)
        self._calls[1][1]()
        self.njev += 1
        return self._j.copy()


class _ScipyResiduals:
    """The residual vector of `prob` (same data, weights, acquisition filter, skipped start, sensor nuisances),
    each run simulated by `solve_ivp`. The simulations are memoised by the physical parameters, so the columns of
    a finite-difference Jacobian that move only the nuisances (which act after the simulation) cost none."""

    def __init__(self, model, dae, exps, prob, method: str, rtol: float, atol: float, compiled: bool = True):
        self.rhs = _ScipyRHS(model, dae, compiled)
        self.exps, self.prob = exps, prob
        self.method, self.rtol, self.atol = method, rtol, atol
        self._memo: dict[bytes, list[np.ndarray]] = {}
        self.simulations = 0

    def simulate(self, e, pv: np.ndarray) -> np.ndarray:
        """Filtered, averaged outputs of one experiment at full parameters `pv`, as ours compares them."""
        from scipy.integrate import solve_ivp

        from identification.problem import filter_and_average
        from workbench.simulation.compile import evaluate_columns

        n, dt = len(e.U), self.prob.dt
        t = dt * np.arange(n)
        self.rhs.bind(e.U, dt, pv)
        x0 = e.x0(pv if self.prob.start_at is None else self.prob.start_at)  # the start ours uses
        sol = solve_ivp(self.rhs.fun, (t[0], t[-1]), x0, method=self.method, t_eval=t, rtol=self.rtol,
                        atol=self.atol, jac=self.rhs.jac)
        if not sol.success:
            raise RuntimeError(f"solve_ivp {self.method}: {sol.message}")
        self.simulations += 1
        Y = evaluate_columns(self.rhs.y, n, sol.y, e.U.T, pv)[0].T
        return filter_and_average(e.sos, e.average, Y)[e.skip:]

    def __call__(self, w: np.ndarray) -> np.ndarray:
        prob = self.prob
        key = np.asarray(w[: prob.n_params], dtype=float).tobytes()
        if key not in self._memo:
            pv = prob.full_params(w[: prob.n_params])
            if len(self._memo) > prob.n_params + 1:  # the base point and its finite-difference neighbours
                self._memo.pop(next(iter(self._memo)))
            self._memo[key] = [self.simulate(e, pv) for e in self.exps]
        gains, offsets = prob.sensor_model(w)
        parts = [((e.Y - (1.0 + gains[i]) * Y - offsets[i]) / prob.scales).T.ravel()
                 for i, (e, Y) in enumerate(zip(self.exps, self._memo[key], strict=True))]
        return np.concatenate(parts)


def x_scale(prob) -> np.ndarray:
    """Typical magnitudes of the unknowns for least_squares: one tolerance per parameter, one residual scale per
    offset, GAIN_SCALE per sensor gain (on a one-run trial, x_scale="jac" took about three times the evaluations
    and Jacobians of this)."""
    out = np.ones(prob.size)
    if prob.nuisance == "shared":
        out[prob.n_params:prob.n_params + len(prob.gain_channels)] = GAIN_SCALE
    return out


def _scipy(model, dae, exps, prob, method: str = SCIPY_METHOD, rtol: float = SCIPY_RTOL,
           diff_step: float = DIFF_STEP, max_nfev: int = MAX_NFEV, scale: np.ndarray | str | None = None):
    """least_squares (trf, 2-point finite differences) over solve_ivp simulations, the residual built as ours."""
    from scipy.optimize import least_squares

    t0 = _clock()  # from building the right-hand side, as ours is timed from building its simulators
    fun = _ScipyResiduals(model, dae, exps, prob, method, rtol, ATOL)
    lo, hi = prob.bounds()
    res = least_squares(fun, prob.initial_guess(), jac="2-point", method="trf", bounds=(lo, hi),
                        diff_step=diff_step, x_scale=x_scale(prob) if scale is None else scale, max_nfev=max_nfev,
                        ftol=FTOL, xtol=XTOL)
    return _clock() - t0, res, fun


def _integration_errors(model, dae, exps, prob, acc) -> dict[str, float]:
    """Largest deviation (in residual units, i.e. channel scales) of each integrator's residuals at nominal from
    Radau at rtol 1e-10: the accuracy the two solvers fit with."""
    w = prob.initial_guess()
    ref = _ScipyResiduals(model, dae, exps, prob, "Radau", REFERENCE_RTOL, REFERENCE_RTOL * 0.1)(w)
    ours = acc.residuals(w)[0]
    theirs = _ScipyResiduals(model, dae, exps, prob, SCIPY_METHOD, SCIPY_RTOL, ATOL)(w)
    return {"ours": float(np.max(np.abs(ours - ref))), "scipy": float(np.max(np.abs(theirs - ref)))}


def _step_errors(fun, acc, w: np.ndarray) -> tuple[int, dict[float, float]]:
    """Relative error of forward-difference Jacobian columns of the scipy residual against IDAS's forward
    sensitivities, per step (tolerances), on the best-determined parameter (returned first): where the step
    drowns in the integration noise."""
    _, J = acc.residuals(w, True)
    j = int(np.argmax(np.linalg.norm(J[:, : acc.n_params], axis=0)))
    r0, out = fun(w), {}
    for h in FD_STEPS:
        wh = w.copy()
        wh[j] += h
        out[h] = float(np.linalg.norm((fun(wh) - r0) / h - J[:, j]) / np.linalg.norm(J[:, j]))
    return j, out


@dataclass
class _Both:
    """The small problem solved both ways, and what the section reports of it."""

    model: object
    ctx: object
    dae: object
    exps: list
    space: object
    prob: object
    acc: object  # our accurate (IDAS) problem
    ours: object
    theirs: object  # scipy's OptimizeResult
    fun: _ScipyResiduals
    t_ours: np.ndarray  # (wall, CPU) s
    t_scipy: np.ndarray
    half: np.ndarray  # our 95 % half-widths (tolerances)
    load: tuple[float, float]  # load average before and after
    log: list[str]  # what our accurate refinement reported

    @property
    def diff(self) -> np.ndarray:
        k = self.prob.n_params
        return np.abs(self.ours.x[:k] - self.theirs.x[:k])

    @property
    def ratio(self) -> np.ndarray:
        return self.t_scipy / self.t_ours


def _solve_both(names: tuple[str, ...] = SMALL_RUNS, window: float = WINDOW_S,
                params: tuple[str, ...] = SMALL_PARAMS) -> _Both:
    import os

    from identification.uncertainty import analyse

    model, _, ctx, dae, exps, space, prob = _small_problem(names, window, params)
    load0, seen = os.getloadavg()[0], len(LOG)
    t_ours, ours, acc = _ours(ctx, prob)
    unc = analyse(ours.jacobian, ours.residuals, acc.segments, space, ours.x)
    t_scipy, theirs, fun = _scipy(model, dae, exps, prob)
    return _Both(model, ctx, dae, exps, space, prob, acc, ours, theirs, fun, t_ours, t_scipy,
                 1.96 * unc.std_tolerances, (load0, os.getloadavg()[0]), LOG[seen:])


def _row(label: str, t: np.ndarray, cost: float, evaluations: str, estimate: np.ndarray, stop: str) -> str:
    shown = ", ".join(f"{x:+.4f}" for x in estimate)
    return f"| {label} | {t[0]:.1f} | {t[1]:.1f} | {cost:.6g} | {evaluations} | {shown} | {stop} |"


def _stop(c: _Both) -> str:
    return f"max_nfev cap ({MAX_NFEV})" if c.theirs.status == 0 else c.theirs.message


def _comparison_lines(c: _Both, names: tuple[str, ...] = SMALL_RUNS, window: float = WINDOW_S) -> list[str]:
    """The full report of the stated problem: table, ratio, agreement, and the checks behind the settings."""
    k, ctx, ours, theirs, fun = c.prob.n_params, c.ctx, c.ours, c.theirs, c.fun
    cross = 0.5 * float(np.sum(c.acc.residuals(theirs.x)[0] ** 2))  # scipy's optimum on our IDAS residuals
    cross_scipy = 0.5 * float(np.sum(fun(ours.x) ** 2))  # ours on scipy's LSODA residuals
    errors = _integration_errors(c.model, c.dae, c.exps, c.prob, c.acc)
    j, steps = _step_errors(fun, c.acc, c.prob.initial_guess())
    compiled = ", compiled to C" if fun.rhs.compiled else " (CasADi VM: no C compiler)"
    per_param = ", ".join(f"{n} {a:.3g} / {b:.3g}" for n, a, b in zip(c.space.names, c.diff, c.half, strict=True))
    # the two integrators' cost at one point differ by their errors: a cost difference of the optima within
    # that is no evidence that either solver stopped short
    noise = abs(cross_scipy - ours.cost)
    verdict = "beyond" if abs(cross - ours.cost) > noise else "within"
    return [
        f"Same problem both ways: closed loop, {len(c.exps)} reference runs ({', '.join(names)}) x "
        f"{window:g} s windows (first {ctx.burn_in:g} s not compared), outputs "
        f"({', '.join(c.dae.output_names)}) at {RATE_HZ:g} Hz through the anti-alias filter, {k} parameters "
        f"({', '.join(c.space.names)}) and {c.prob.n_nuisance} shared sensor nuisances, {c.prob.n_data} "
        f"residuals; one thread (threadpoolctl); load average {c.load[0]:.1f} before the two solves, "
        f"{c.load[1]:.1f} after (2 cores, shared machine).",
        "",
        "| solver | wall (s) | CPU (s) | cost | evaluations | estimate (tolerances from nominal) | stop |",
        "|---|---:|---:|---:|---|---|---|",
        _row(f"ours: LM over compiled fixed-step + AD sensitivities, then Gauss-Newton on IDAS (rtol "
             f"{ctx.options.rtol:g}) residuals", c.t_ours, ours.cost, f"{ours.iterations} iterations",
             ours.x[:k], ours.status),
        _row(f"scipy: least_squares (trf, 2-point FD, diff_step {DIFF_STEP:g}, x_scale) over solve_ivp "
             f"{SCIPY_METHOD} (rtol {SCIPY_RTOL:g}, atol {ATOL:g})", c.t_scipy, theirs.cost,
             f"nfev {theirs.nfev}, njev {theirs.njev}; {fun.simulations} simulations", theirs.x[:k], _stop(c)),
        "",
        f"- Ratio of wall times **{c.ratio[0]:.1f}x** (target >= {TARGET_RATIO:g}x: "
        f"{'met' if c.ratio[0] >= TARGET_RATIO else 'missed'}); of CPU times {c.ratio[1]:.1f}x.",
        f"- Agreement: the optima differ by at most {np.max(c.diff):.3g} tolerances = "
        f"{np.max(c.diff / c.half):.3g} of our 95 % half-width (per parameter, difference / half-width in "
        f"tolerances: {per_param}). Costs of both optima on both residuals: ours {ours.cost:.6g} (IDAS) / "
        f"{cross_scipy:.6g} (LSODA), scipy's {cross:.6g} (IDAS) / {theirs.cost:.6g} (LSODA): on our residuals "
        f"the optima differ by {abs(cross - ours.cost):.3g}, {verdict} the {noise:.3g} by which the two "
        "integrators' costs differ at one point.",
        f"- Integration accuracy at nominal, largest residual deviation from Radau rtol {REFERENCE_RTOL:g} "
        f"(residual units): ours (IDAS rtol {ctx.options.rtol:g}) {errors['ours']:.2g}, scipy "
        f"({SCIPY_METHOD} rtol {SCIPY_RTOL:g}) {errors['scipy']:.2g}.",
        f"- Finite-difference step: relative error of a forward-difference column ({c.space.names[j]}, at "
        "nominal) against IDAS forward sensitivities, by step in tolerances: "
        + ", ".join(f"{h:.2g}: {e:.2g}" for h, e in steps.items())
        + f" (the first is scipy's default relative step); the baseline uses diff_step {DIFF_STEP:g} (times "
        "max(1, |x|)), where the integration noise and the truncation error are both small.",
        f"- Baseline as written: the right-hand side is one SX CasADi Function of the model{compiled} (leak flow "
        f"by {NEWTON_STEPS} unrolled Newton steps, the model's `solve_alg_unrolled`) with its exact state "
        "Jacobian for the stiff integrator, called through `Function.buffer`; inputs first-order hold as in ours; "
        "simulations memoised by the physical parameters, so FD columns of the nuisances cost no simulation.",
        _where_time_goes(c),
        "- Ours' log: " + "; ".join(c.log) + ".",
        "",
    ]


def _where_time_goes(c: _Both) -> str:
    return (f"- Where the time goes: the baseline spends {c.t_scipy[1] / c.fun.simulations:.2f} s CPU per "
            f"simulation of one run, and each of its Jacobians costs {c.prob.n_params} simulations per run "
            f"({len(c.exps)} runs); ours {c.t_ours[1] / max(c.ours.iterations, 1):.2f} s CPU per iteration (a "
            "Jacobian and a trial step, all runs).")


def _scaling_lines(c: _Both) -> list[str]:
    """The same runs and windows with the model's default parameter set: how the ratio grows with the number of
    parameters (each finite-difference Jacobian costs one simulation per parameter and run)."""
    return [
        f"Same runs and windows with the model's default set of {c.prob.n_params} parameters "
        f"({', '.join(c.space.names)}): ours {c.t_ours[0]:.1f} s wall / {c.t_ours[1]:.1f} s CPU "
        f"({c.ours.iterations} iterations, cost {c.ours.cost:.6g}), scipy {c.t_scipy[0]:.1f} s / "
        f"{c.t_scipy[1]:.1f} s (nfev {c.theirs.nfev}, njev {c.theirs.njev}, {c.fun.simulations} simulations, "
        f"cost {c.theirs.cost:.6g}, stop: {_stop(c)}): ratio **{c.ratio[0]:.1f}x** wall, {c.ratio[1]:.1f}x CPU; "
        f"optima within {np.max(c.diff / c.half):.3g} of our 95 % half-width (largest difference "
        f"{np.max(c.diff):.3g} tolerances, {c.space.names[int(np.argmax(c.diff / c.half))]}); load average "
        f"{c.load[0]:.1f} / {c.load[1]:.1f}.",
        "",
    ]


def _default_parameters() -> tuple[str, ...]:
    from identification.defaults import default_parameters
    from workbench.model import ModelConfig, build_model

    return default_parameters(build_model(ModelConfig(standby=False, load="bench")))


def _reference_lines() -> tuple[list[str], np.ndarray, object]:
    import os

    t_ref, cal = _reference_fit()
    ident = sum(p.determination == "determined" for p in cal.parameters_)
    fits = {(f.run, f.channel): f.fit_percent for f in cal.validation_}
    lines = [
        f"Reference fit (defaults: {len(cal.parameters_)} parameters, {len(cal.result_.fit_runs)} runs, held out "
        f"{', '.join(cal.result_.holdout_runs)}), one thread: **{t_ref[0]:.0f} s** wall (target <= "
        f"{TARGET_S:g} s: {'met' if t_ref[0] <= TARGET_S else 'missed'}), {t_ref[1]:.0f} s CPU, load average "
        f"{os.getloadavg()[0]:.1f} at the end; {ident} of {len(cal.parameters_)} parameters determined; "
        "held-out fit: "
        + ", ".join(f"{c} {v:.1f} %" for (_, c), v in fits.items()) + ".",
        "",
    ]
    return lines, t_ref, cal


def _reference_problem_lines(t_ref: np.ndarray, cal) -> list[str]:
    """scipy on the reference fit's own problem: the least-squares problem of its final estimate (closed loop,
    all fitted runs and windows, the default parameters, the shared sensor nuisances, its residual scales and
    starts), from nominal as ours started; against the whole `Calibrator.fit` (stages, covariance, validation)."""
    import os

    from workbench.model import ModelConfig, build_model

    prob = cal.problem_
    model = build_model(ModelConfig(standby=False, load="bench"))
    load0 = os.getloadavg()[0]
    t_scipy, theirs, fun = _scipy(model, prob.dae, prob.experiments, prob)
    load1 = os.getloadavg()[0]
    k, ours = prob.n_params, cal.solver_result_
    half = 1.96 * cal.uncertainty_.std_tolerances
    diff = np.abs(ours.x[:k] - theirs.x[:k])
    cross = 0.5 * float(np.sum(prob.residuals(theirs.x)[0] ** 2))  # scipy's optimum on our IDAS residuals
    ratio = t_scipy / t_ref
    worst = int(np.argmax(diff / half))
    return [
        f"The reference fit's own problem solved by the baseline (the least-squares problem of the final "
        f"estimate: closed loop, {len(prob.experiments)} runs x {cal.window.lengths_s[-1]:g} s windows, {k} "
        f"parameters and "
        f"{prob.n_nuisance} shared sensor nuisances, {prob.n_data} residuals, the reference fit's residual "
        f"scales and starts), from nominal, against the whole reference fit above (its stages, covariance and "
        f"validation included): scipy {t_scipy[0]:.0f} s wall / {t_scipy[1]:.0f} s CPU (nfev {theirs.nfev}, njev "
        f"{theirs.njev}, {fun.simulations} simulations of one run, {t_scipy[1] / fun.simulations:.2f} s CPU each; "
        f"stop: {'max_nfev cap' if theirs.status == 0 else theirs.message}); ratio **{ratio[0]:.1f}x** wall, "
        f"{ratio[1]:.1f}x CPU (target >= {TARGET_RATIO:g}x: {'met' if ratio[0] >= TARGET_RATIO else 'missed'}); "
        f"optima within {np.max(diff / half):.3g} of our 95 % half-width (largest difference "
        f"{np.max(diff):.3g} tolerances, {prob.space.names[worst]}); cost on our IDAS residuals: ours "
        f"{ours.cost:.6g}, scipy's optimum {cross:.6g} ({theirs.cost:.6g} on its own LSODA residuals); load "
        f"average {load0:.1f} / {load1:.1f}.",
        "",
    ]


def run() -> str:
    from threadpoolctl import threadpool_limits

    lines = ["## Calibration (`identification`, `workbench fit`)", ""]
    with threadpool_limits(1):
        lines += _comparison_lines(_solve_both())
        lines += _scaling_lines(_solve_both(params=_default_parameters()))
        ref_lines, t_ref, cal = _reference_lines()
        lines += ref_lines + _reference_problem_lines(t_ref, cal)
    lines += [
        "Command: `python -m benchmarks.run fit` (a first run also compiles ours' fixed-step functions and the "
        "baseline's right-hand side, cached afterwards in `~/.cache/ehsa-workbench/`).",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(run())
