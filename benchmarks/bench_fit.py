"""Benchmark: calibration wall time on one core, and the same problem solved the textbook way.

1. **Reference fit**: `Calibrator` with its documented defaults on the shipped reference campaign (12 runs at
   85-100 % supply x 0/30/60 % load; one held out, leakage runs excluded), threads = 1. Target <= 120 s.
2. **Same problem, two ways** (both in this run): the closed-loop least-squares problem on two reference runs
   (1.5 s windows from the hold at zero, the first 0.5 s not compared, outputs at 100 Hz through the bench's
   anti-alias filter, three parameters, the shared sensor offsets and rod-LVDT gain as nuisances; small so that
   the finite-difference solver finishes in minutes), solved by
   - ours: Levenberg-Marquardt over the compiled fixed-step simulator with exact (AD) sensitivities, then
     Gauss-Newton corrections on IDAS residuals;
   - `scipy.optimize.least_squares` (trf) over `scipy.integrate.solve_ivp` (LSODA, rtol 1e-8) simulations of
     the same model (CasADi right-hand side with the leak flow solved by the model's rootfinder) with
     finite-difference Jacobians ("2-point");
   and the ratio of wall times (target >= 20x) and the agreement of the two optima (in tolerances and in units
   of our 95 % half-widths) are stated.

`run()` returns a Markdown section; `python -m benchmarks.bench_fit` prints it.
"""

from __future__ import annotations

import time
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


def _reference_fit() -> tuple[float, object]:
    from identification.calibrator import Calibrator
    from identification.data import read_runs

    runs = read_runs([str(p) for p in sorted(REFERENCE.glob("run_*.parquet"))])
    t0 = time.perf_counter()
    cal = Calibrator(holdout=[HOLDOUT], threads=1).fit(runs)
    return time.perf_counter() - t0, cal


def _small_problem():
    from identification.calibrator import Calibrator
    from identification.data import read_runs
    from identification.problem import MultiExperimentProblem, parameter_space
    from identification.simulator import full_dae
    from identification.stages import default_stages, experiments
    from workbench.model import ModelConfig, ParameterSet, build_model

    model = build_model(ModelConfig(standby=False, load="bench"))
    table = ParameterSet.nominal()
    runs = read_runs([str(REFERENCE / f"{name}.parquet") for name in SMALL_RUNS])
    cal = Calibrator(model=model, table=table)
    ctx = _context(cal, model, table)
    stage = default_stages(model)[-1]
    dae = full_dae(model, stage.outputs)
    exps = experiments(dae, runs, ctx, WINDOW_S, filter_outputs=True)
    space = parameter_space(table, SMALL_PARAMS)
    scales = np.array([np.std(e.Y, axis=0) for e in exps]).mean(axis=0) * 0.01
    prob = MultiExperimentProblem(dae, exps, space, table.values, method="fixed", nuisance="shared",
                                  scales=scales, options=ctx.options, compile=True)
    return model, table, ctx, dae, exps, space, prob


def _context(cal, model, table):
    from identification.simulator import IntegratorOptions
    from identification.stages import StageContext

    return StageContext(model=model, base_params=table.values.copy(),
                        initial_state=cal._initial_state(model, table), rate=RATE_HZ, start=cal._start,
                        options=IntegratorOptions(rtol=1e-7, atol=1e-8))


def _ours(ctx, prob):
    from identification.solver import levenberg_marquardt
    from identification.stages import accurate_refinement

    t0 = time.perf_counter()
    lo, hi = prob.bounds()
    res = levenberg_marquardt(prob.residuals, prob.initial_guess(), lo, hi)
    acc, res = accurate_refinement(prob, res, ctx)
    return time.perf_counter() - t0, res, acc


def _scipy(dae, exps, space, prob):
    """least_squares over solve_ivp with finite-difference Jacobians, the residual built exactly as ours."""
    import casadi as ca
    from scipy.integrate import solve_ivp
    from scipy.optimize import least_squares

    from identification.problem import filter_and_average

    z_of = ca.rootfinder("z", "newton", ca.Function("g", [dae.z, ca.vertcat(dae.x, dae.u, dae.p)], [dae.alg]))
    xm, pm, um = ca.MX.sym("x", dae.nx), ca.MX.sym("p", dae.p.shape[0]), ca.MX.sym("u", dae.u.shape[0])
    zm = z_of(ca.MX.zeros(dae.nz), ca.vertcat(xm, um, pm))
    fode = ca.Function("f", [dae.x, dae.z, dae.u, dae.p], [dae.ode])
    fy = ca.Function("y", [dae.x, dae.z, dae.u, dae.p], [dae.y])
    rhs = ca.Function("rhs", [xm, um, pm], [fode(xm, zm, um, pm)])
    out = ca.Function("out", [xm, um, pm], [fy(xm, zm, um, pm)])

    def residuals(w: np.ndarray) -> np.ndarray:
        pv = prob.full_params(w[: prob.n_params])
        gains, offsets = prob.sensor_model(w)
        parts = []
        for i, e in enumerate(exps):
            t = e.run.time[: len(e.U)]
            U = e.U

            def f(tt, xx, U=U, t=t):
                uu = np.array([np.interp(tt, t, U[:, k]) for k in range(U.shape[1])])
                return np.asarray(rhs(xx, uu, pv)).ravel()

            sol = solve_ivp(f, (t[0], t[-1]), e.x0(pv), method="LSODA", t_eval=t, rtol=1e-8, atol=1e-10)
            if not sol.success:
                raise RuntimeError(sol.message)
            Y = np.column_stack([np.asarray(out(sol.y[:, k], U[k], pv)).ravel() for k in range(len(t))]).T
            Yf = (1.0 + gains[i]) * filter_and_average(e.sos, e.average, Y)[e.skip:] + offsets[i]
            parts.append(((e.Y - Yf) / prob.scales).T.ravel())
        return np.concatenate(parts)

    t0 = time.perf_counter()
    lo, hi = prob.bounds()
    res = least_squares(residuals, prob.initial_guess(), jac="2-point", method="trf", bounds=(lo, hi))
    return time.perf_counter() - t0, res


def run() -> str:
    from identification.uncertainty import analyse

    lines = ["## Calibration (`identification`, `workbench fit`)", ""]
    _, _, ctx, dae, exps, space, prob = _small_problem()
    t_ours, ours, acc = _ours(ctx, prob)
    unc = analyse(ours.jacobian, ours.residuals, acc.segments, space, ours.x)
    t_scipy, theirs = _scipy(dae, exps, space, prob)
    d_ours, d_scipy = ours.x[: len(space.names)], theirs.x[: len(space.names)]
    half = 1.96 * unc.std_tolerances
    lines += [
        f"Same problem both ways: closed loop, {len(exps)} reference runs x {WINDOW_S:g} s windows, outputs at "
        f"{RATE_HZ:g} Hz, {len(space.names)} parameters ({', '.join(space.names)}), one core.", "",
        "| solver | wall time (s) | cost | estimate (tolerances from nominal) |", "|---|---|---|---|",
        f"| ours: LM over compiled fixed-step + AD sensitivities, IDAS refinement | {t_ours:.1f} | "
        f"{ours.cost:.6g} | {', '.join(f'{v:+.3f}' for v in d_ours)} |",
        f"| scipy least_squares (trf, 2-point FD) over solve_ivp LSODA | {t_scipy:.1f} | "
        f"{0.5 * float(theirs.fun @ theirs.fun):.6g} | {', '.join(f'{v:+.3f}' for v in d_scipy)} |", "",
        f"Ratio {t_scipy / t_ours:.1f}x (target >= {TARGET_RATIO:g}x). Largest difference of the two optima: "
        f"{np.max(np.abs(d_ours - d_scipy)):.3g} tolerances = "
        f"{np.max(np.abs(d_ours - d_scipy) / half):.3g} of our 95 % half-width.", "",
    ]
    t_ref, cal = _reference_fit()
    ident = sum(p.identifiable for p in cal.parameters_)
    fits = {(f.run, f.channel): f.fit_percent for f in cal.validation_}
    lines += [
        f"Reference fit (defaults: {len(cal.parameters_)} parameters, {len(cal.result_.fit_runs)} runs, held out "
        f"{', '.join(cal.result_.holdout_runs)}), one thread: **{t_ref:.0f} s** (target <= {TARGET_S:g} s); "
        f"{ident} parameters identifiable; held-out fit: "
        + ", ".join(f"{c} {v:.1f} %" for (_, c), v in fits.items()) + ".",
        "",
        "Command: `python -m benchmarks.bench_fit` (first run includes compiling the fixed-step step functions, "
        "cached afterwards in `~/.cache/ehsa-workbench/identification`).",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(run())
