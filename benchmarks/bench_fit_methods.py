"""Benchmark: the solver of the least-squares fit, Levenberg-Marquardt against IPOPT with the Gauss-Newton
Hessian, and ten starts over the tolerance band.

The problem is the reduced reference closed-loop fit of `tests/test_identification_reference.py`: the six
fitted reference runs (85-100 % supply x 0/30/60 % load, run_07 held out), the closed-loop stage alone, one
2.5 s window per run (staggered along the test sequence, the first 0.5 s not compared), outputs at 100 Hz
through the bench's anti-alias filter, the documented default parameters, the shared sensor offsets and
rod-LVDT gain as nuisances, the compiled fixed-step simulator with exact sensitivities. It is built the way
`identification.stages.fit_stage` builds its last pass: a first Levenberg-Marquardt pass from nominal with the
first-guess residual scales (2 % of each channel's spread) sets the residual scales (iterative reweighting);
the compared problem is the reweighted one. (The final Gauss-Newton corrections on IDAS residuals that
`fit_stage` adds are the same for either solver and not timed here.)

1. **LM against IPOPT-GN**: both from nominal (`identification.solver.levenberg_marquardt` with the Calibrator's
   settings, `ipopt_gauss_newton` with IPOPT's defaults): wall and CPU time, residual-only and Jacobian
   (residuals with sensitivities) evaluations, iterations, final cost, and the largest difference of the two
   optima in units of the 95 % half-widths.
2. **Ten starts**: a Latin hypercube (seeded numpy Generator) over +-2 production tolerances of the estimated
   parameters (the box is +-4), nuisances at zero; LM from each. The 95 % intervals are those of
   `identification.uncertainty.analyse` at the best optimum (Newey-West covariance; without the consider term
   of the unestimated parameters, so narrower than the Calibrator's, which makes the test stricter); a start
   reaches the optimum when every parameter ends within its 95 % half-width of the best one. Target >= 9 of 10.

One thread (threadpoolctl, `threads=1`). `run()` returns a Markdown section; `python -m benchmarks.run
fit_methods` writes it to RESULTS.md. `EHSA_BENCH_RUNS` / `EHSA_BENCH_STARTS` reduce the runs / starts for a
trial run.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).resolve().parent.parent / "bench_data" / "reference"
#: (supply fraction, load fraction) of the fitted runs, as in tests/test_identification_reference.py
FIT = ((0.85, 0.0), (0.85, 0.6), (0.90, 0.3), (0.95, 0.6), (1.00, 0.0), (1.00, 0.3))
WINDOW_S = 2.5
RATE_HZ = 100.0
STARTS = 10
SPREAD = 2.0  # production tolerances: the half-width of the Latin hypercube of starts
SEED = 20261214
TARGET = 9
IPOPT_MAX_ITER = 100
IPOPT_LOOSE = 1e-3  # tolerance on IPOPT's scaled NLP error: near the optimum its default 1e-8 is below the noise
IPOPT_WALL_S = 120.0  # IPOPT stalls in line searches of ~50 residual evaluations each: cap its time


def _clock() -> np.ndarray:
    return np.array([time.perf_counter(), time.process_time()])


def _runs(n: int):
    from identification.data import read_runs

    by_setting = {}
    for run in read_runs([str(p) for p in sorted(REFERENCE.glob("run_*.parquet"))]):
        if not float(run.metadata.get("leakage_setting") or 0.0):
            meta = run.metadata
            by_setting[(round(float(meta["supply_fraction"]), 2), round(float(meta["load_fraction"]), 2))] = run
    return [by_setting[k] for k in FIT[:n]]


class Counted:
    """`fun(x, jac)` of a problem, counting residual-only and Jacobian evaluations."""

    def __init__(self, fun):
        self.fun, self.residuals, self.jacobians = fun, 0, 0

    def __call__(self, x, jac=False):
        if jac:
            self.jacobians += 1
        else:
            self.residuals += 1
        return self.fun(x, jac)


def build_problem(n_runs: int = len(FIT)):
    """The reweighted closed-loop problem (see the module docstring) and the first pass's solver result."""
    from identification import Calibrator, WindowSpec
    from identification.defaults import default_parameters
    from identification.problem import parameter_space
    from identification.simulator import reduce_dae
    from identification.stages import default_stages, experiments, solve_pass

    runs = _runs(n_runs)
    cal = Calibrator(stages=(), window=WindowSpec(lengths_s=(WINDOW_S,), rate_hz=RATE_HZ), threads=1)
    ctx, model, table = cal.stage_context(runs)
    space = parameter_space(table, default_parameters(model), cal.box)
    stage = default_stages(model, cal.window.lengths_s)[-1]
    dae = reduce_dae(model, stage.forced, stage.outputs)
    used = set(dae.used_parameters())
    sub = space.subset([n for n, i in zip(space.names, space.index, strict=True) if i in used])
    exps = experiments(dae, runs, ctx, WINDOW_S)
    scales = np.array([0.02 * np.std(np.concatenate([e.Y[:, c] for e in exps])) + 1e-300
                       for c in range(len(dae.output_names))])
    first = _stage_problem(dae, exps, sub, ctx, stage, scales, ctx.base_params)
    t0 = _clock()
    res0 = solve_pass(first, first.initial_guess(), max_iter=ctx.max_iter, names=sub.names)
    t_first = _clock() - t0
    scales = np.maximum(first.channel_rms(res0.residuals[: first.n_data]), 1e-300)
    # fit_stage starts the reweighted pass where the first one ended (and, where it holds the runs' start,
    # holds it there); the solvers below start it from nominal
    problem = _stage_problem(dae, exps, sub, ctx, stage, scales, first.full_params(res0.x[: first.n_params]))
    return problem, res0, t_first, [r.name for r in runs]


def jacobian_check(problem, w: np.ndarray, step: float = 1e-4) -> list[tuple[str, float]]:
    """Relative error (2-norm over all rows) of each parameter's Jacobian column against central differences
    of the same problem's residuals (a step of `step` tolerances; the residuals are smooth at this scale)."""
    _, J = problem.residuals(w, True)
    out = []
    for i, name in enumerate(problem.space.names):
        e = np.zeros(problem.size)
        e[i] = step
        fd = (problem.residuals(w + e)[0] - problem.residuals(w - e)[0]) / (2 * step)
        out.append((name, float(np.linalg.norm(J[:, i] - fd) / max(np.linalg.norm(fd), 1e-300))))
    return out


def _stage_problem(dae, exps, sub, ctx, stage, scales, start: np.ndarray):
    """`identification.stages._problem` as `fit_stage` calls it; with `start` (the pass's starting parameters,
    SI) where that helper takes the parameters the runs' steady start is held at (`start_at`)."""
    import inspect

    from identification.stages import _problem

    args = (dae, exps, sub, ctx.base_params, ctx, stage.method, scales, stage.prior)
    return _problem(*args, start) if "start_at" in inspect.signature(_problem).parameters else _problem(*args)


def frozen_start(problem):
    """`problem` with each run's initial state held at its value for nominal parameters (instead of the steady
    state recomputed for every parameter vector): a problem whose Jacobian is the derivative of its residuals."""
    import copy
    from dataclasses import replace

    p = problem.full_params(np.zeros(problem.n_params))
    out = copy.copy(problem)
    out.experiments = [replace(e, x0=_constant(np.array(e.x0(p)))) for e in problem.experiments]
    return out


def _constant(x0: np.ndarray):
    return lambda _p: x0


def _solve(label: str, solver, problem, w0: np.ndarray, **kw) -> dict:
    lo, hi = problem.bounds()
    fun = Counted(problem.residuals)
    t0 = _clock()
    res = solver(fun, w0, lo, hi, names=problem.space.names, raise_on_failure=False, **kw)
    wall, cpu = _clock() - t0
    return {"label": label, "result": res, "wall": wall, "cpu": cpu, "residuals": fun.residuals,
            "jacobians": fun.jacobians}


def half_widths(problem, res) -> np.ndarray:
    """95 % half-widths (tolerances) of the parameters at a solver result (`identification.uncertainty`)."""
    from identification.uncertainty import analyse

    r, J = res.residuals, res.jacobian
    return 1.96 * analyse(J, r, problem.segments, problem.space, res.x).std_tolerances


def _distance(problem, x: np.ndarray, best: np.ndarray, half: np.ndarray) -> tuple[float, float]:
    d = np.abs(x[: problem.n_params] - best[: problem.n_params])
    return float(np.max(d)), float(np.max(d / half))


def starts(problem, n: int, seed: int = SEED) -> np.ndarray:
    """`n` starting points (w, nuisances at zero): a Latin hypercube over +-SPREAD tolerances."""
    from scipy.stats import qmc

    k = problem.n_params
    unit = qmc.LatinHypercube(d=k, seed=np.random.default_rng(seed)).random(n)
    return np.array([problem.initial_guess(d) for d in qmc.scale(unit, -SPREAD * np.ones(k), SPREAD * np.ones(k))])


def _solver_table(rows: list[dict], problem, best, half) -> list[str]:
    lines = ["| solver | wall s | CPU s | residual evaluations | Jacobian evaluations | iterations | status | "
             "final cost | max abs difference from the best, tolerances | ... in 95 % half-widths |",
             "|---|---:|---:|---:|---:|---:|---|---:|---:|---:|"]
    for row in rows:
        res = row["result"]
        tol, hw = _distance(problem, res.x, best.x, half)
        lines.append(f"| {row['label']} | {row['wall']:.1f} | {row['cpu']:.1f} | {row['residuals']} | "
                     f"{row['jacobians']} | {res.iterations} | {res.status} | {res.cost:.6g} | {tol:.3g} | "
                     f"{hw:.3g} |")
    return lines


def _verdict(lm: dict, ip: dict, problem, best, half) -> str:
    a, b = lm["result"], ip["result"]
    if not b.converged and a.converged:
        return (f"**Levenberg-Marquardt is the better solver here**: IPOPT-GN stopped without a solution "
                f"({b.status}) after {ip['wall']:.0f} s with cost {b.cost:.6g}, LM converged in "
                f"{lm['wall']:.0f} s to cost {a.cost:.6g}.")
    if not a.converged and b.converged:
        return f"**IPOPT-GN is the better solver here**: LM did not converge ({a.status}), IPOPT-GN did."
    same = _distance(problem, a.x, b.x, half)[1] <= 1.0
    faster = "IPOPT-GN" if ip["wall"] < lm["wall"] else "Levenberg-Marquardt"
    lower = ("IPOPT-GN" if b.cost < a.cost else "Levenberg-Marquardt") + " reached the lower cost"
    if abs(a.cost - b.cost) <= 1e-6 * a.cost:
        lower = "the costs agree to 1e-6"
    where = "the same optimum (within its 95 % intervals)" if same else "different points"
    return (f"Both converged, to {where}; "
            f"{faster} was faster ({lm['wall']:.0f} s LM, {ip['wall']:.0f} s IPOPT-GN), {lower} "
            f"({a.cost:.9g} LM, {b.cost:.9g} IPOPT-GN).")


def _start_text(problem) -> list[str]:
    if getattr(problem, "start_at", None) is None:
        return ["Each run's initial state is the model's steady state for the current parameters (`Calibrator."
                "_initial_state`), but the simulator's sensitivities start from a given state (zero initial "
                "sensitivity): the Jacobian misses the initial state's dependence on the parameters. With the "
                "initial state frozen at its nominal value ('frozen start', `frozen_start`), the same Jacobian is "
                "the derivative of the residuals:"]
    return ["`fit_stage` holds each run's initial state at the model's steady state for the pass's starting "
            "parameters (`start_at`; here the first pass's result), so that the simulator's sensitivities, which "
            "start from a given state, are the derivative of the residuals; 'frozen start' (`frozen_start`) holds "
            "it at the steady state for nominal parameters instead:"]


def run() -> str:
    from threadpoolctl import threadpool_limits

    from identification.solver import ipopt_gauss_newton, levenberg_marquardt
    from identification.stages import pass_options

    n_runs = int(os.environ.get("EHSA_BENCH_RUNS", len(FIT)))
    n_starts = int(os.environ.get("EHSA_BENCH_STARTS", STARTS))
    with threadpool_limits(1):
        problem, first, t_first, names = build_problem(n_runs)
        w0 = problem.initial_guess()
        frozen = frozen_start(problem)
        check = jacobian_check(problem, w0)
        check_frozen = jacobian_check(frozen, w0)
        compared = {}
        for label, prob in (("as built", problem), ("frozen start", frozen)):
            compared[label] = (
                _solve("Levenberg-Marquardt", levenberg_marquardt, prob, w0, max_iter=40, **pass_options(prob)),
                _solve(f"IPOPT-GN, tol {IPOPT_LOOSE:g}", ipopt_gauss_newton, prob, w0, max_iter=IPOPT_MAX_ITER,
                       tol=IPOPT_LOOSE, ipopt_options={"max_wall_time": IPOPT_WALL_S}),
                _solve("IPOPT-GN, tol 1e-8 (default)", ipopt_gauss_newton, prob, w0, max_iter=IPOPT_MAX_ITER,
                       ipopt_options={"max_wall_time": IPOPT_WALL_S}))
        lm, ip, ip_default = compared["as built"]
        ends = [_solve(f"start {k + 1}", levenberg_marquardt, problem, s, max_iter=40, **pass_options(problem))
                for k, s in enumerate(starts(problem, n_starts))]
    solved = [row["result"] for row in [lm, ip, ip_default, *ends] if row["result"].converged] or [lm["result"]]
    best = min(solved, key=lambda r: r.cost)
    half = half_widths(problem, best)
    f_lm, f_ip, f_ip_default = compared["frozen start"]
    f_solved = [row["result"] for row in (f_lm, f_ip, f_ip_default) if row["result"].converged] or [f_lm["result"]]
    f_best = min(f_solved, key=lambda r: r.cost)
    f_half = half_widths(frozen, f_best)
    k = problem.n_params
    lines = [
        "## Fit solver: Levenberg-Marquardt against IPOPT-GN, and ten starts (`identification.solver`)",
        "",
        f"Reduced reference closed-loop problem ({len(names)} fitted runs: {', '.join(names)}; one {WINDOW_S:g} s "
        f"window each, staggered; outputs at {RATE_HZ:g} Hz; {k} parameters and {problem.n_nuisance} sensor "
        f"nuisances; {problem.n_data} residuals; compiled fixed-step simulator, exact sensitivities), one thread. "
        f"Residual scales from a first LM pass from nominal ({first.iterations} iterations, {t_first[0]:.0f} s), "
        "as `fit_stage` reweights; the problem below is the reweighted one.",
        "",
        "### Jacobian against central differences of the residuals (at nominal, step 1e-4 tolerances)",
        "",
        *_start_text(problem),
        "",
        "| parameter | relative error of the Jacobian column, as built | with a frozen start |",
        "|---|---:|---:|",
        *[f"| {n} | {e:.2g} | {f:.2g} |" for (n, e), (_, f) in zip(check, check_frozen, strict=True)],
        "",
        "### From nominal, the problem as `fit_stage` builds it",
        "",
        *_solver_table([lm, ip, ip_default], problem, best, half),
        "",
        _verdict(lm, ip, problem, best, half),
        "",
        "### From nominal, frozen start (Jacobian consistent with the residuals)",
        "",
        *_solver_table([f_lm, f_ip, f_ip_default], frozen, f_best, f_half),
        "",
        _verdict(f_lm, f_ip, frozen, f_best, f_half),
        "",
        f"IPOPT-GN: `ipopt_gauss_newton`, IPOPT's defaults but its tolerance on the scaled NLP error (1e-8 by "
        f"default; and a looser {IPOPT_LOOSE:g}), capped at "
        f"{IPOPT_MAX_ITER} iterations and {IPOPT_WALL_S:g} s; the verdict compares LM with the tol "
        f"{IPOPT_LOOSE:g} run. LM with the Calibrator's settings (40 iterations). The best optimum is the "
        "lowest-cost converged point of the solves of that problem (for the problem as built, the ten starts' "
        "included); the half-widths are those at it.",
        "",
        f"### {n_starts} starts (Latin hypercube over +-{SPREAD:g} tolerances, seed {SEED}; LM)",
        "",
        "| start | farthest start coordinate, tolerances | final cost | iterations | status | max abs difference "
        "from the best, 95 % half-widths | reached the best optimum |",
        "|---|---:|---:|---:|---|---:|---|",
    ]
    reached = 0
    for k_, row in enumerate(ends):
        res = row["result"]
        hw = _distance(problem, res.x, best.x, half)[1]
        ok = res.converged and hw <= 1.0
        reached += ok
        start = starts(problem, n_starts)[k_]
        lines.append(f"| {k_ + 1} | {np.max(np.abs(start[:k])):.2f} | {res.cost:.6g} | {res.iterations} | "
                     f"{res.status} | {hw:.3g} | {'yes' if ok else 'no'} |")
    lines += [
        "",
        f"**{reached} of {n_starts}** starts reach the best optimum within its 95 % intervals (target >= "
        f"{TARGET} of 10: {'met' if reached >= TARGET * n_starts / 10 else 'missed'}); within a tenth of the "
        f"half-widths: {sum(_distance(problem, r['result'].x, best.x, half)[1] <= 0.1 for r in ends)}.",
        "",
        "Best optimum and its 95 % half-widths (tolerances; `identification.uncertainty.analyse`, Newey-West, "
        "without the consider term):",
        "",
        "| parameter | estimate | 95 % half-width |",
        "|---|---:|---:|",
        *[f"| {n} | {best.x[i]:+.3f} | {half[i]:.3g} |" for i, n in enumerate(problem.space.names)],
        "",
        f"Command: `python -m benchmarks.run fit_methods`; load average {os.getloadavg()[0]:.1f} at the end "
        f"(the machine is shared: CPU time is the steadier figure).",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(run())
