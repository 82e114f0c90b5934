"""Least-squares solvers for small-parameter, many-residual problems: bounded Levenberg-Marquardt (what the
Calibrator uses) and IPOPT with the exact Gauss-Newton Hessian (`ipopt_gauss_newton`, for comparison).

Both minimise 0.5*||r(x)||^2 in a box with the Gauss-Newton Hessian J'J. Compared by `python -m benchmarks.run
fit_methods` on the reduced reference closed-loop problem (figures in benchmarks/RESULTS.md, section
bench_fit_methods, not here, so they cannot go stale): IPOPT-GN comes near LM's optimum but then stalls in its
line searches (the fixed-step cost is not smooth at the scale of the last steps) until its time cap, while LM
converges, from nominal and from starts over the tolerance box alike. LM is therefore the Calibrator's solver.

The cost is all in the simulations: LM spends one simulation per trial step, with its Jacobian when the
simulator gives the same residuals either way (fixed step: `jacobian_at_trial`), else one Jacobian more per
accepted step; its box constraints are handled by projecting the step (the parameters rarely reach the box).

The damping follows Nielsen's rule (lambda scaled by max(1/3, 1 - (2 rho - 1)^3) on success, doubled growth on
failure) on Marquardt's diagonal scaling. A solver that does not converge raises `ComputationError` with the
status and the last iterate; it is never silently accepted.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from bench_data.errors import ComputationError


@dataclass(frozen=True)
class SolverResult:
    x: np.ndarray
    cost: float  # 0.5 * ||r||^2
    iterations: int
    status: str  # "converged: <test>" or the failure
    converged: bool
    residuals: np.ndarray
    jacobian: np.ndarray
    history: tuple[dict, ...] = field(default=())


class NotConvergedError(ComputationError):
    """The solver stopped without meeting its convergence tests."""

    def __init__(self, status: str, x: np.ndarray, cost: float, names: tuple[str, ...] = ()):
        self.status, self.x, self.cost = status, np.asarray(x), float(cost)
        shown = ", ".join(f"{n}={v:+.3g}" for n, v in zip(names or (), self.x, strict=False))
        super().__init__(f"parameter fit did not converge ({status}); cost {cost:.6g}; last iterate "
                         f"(tolerances from nominal): {shown or np.array2string(self.x, precision=3)}")


def levenberg_marquardt(
    fun: Callable[[np.ndarray, bool], tuple[np.ndarray, np.ndarray | None]],
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    max_iter: int = 40,
    ftol: float = 1e-8,
    xtol: float = 1e-5,
    gtol: float = 1e-9,
    lam0: float = 1e-3,
    ftol_abs: float = 1e-4,
    log: Callable[[dict], None] | None = None,
    names: tuple[str, ...] = (),
    raise_on_failure: bool = True,
    jacobian_at_trial: bool = False,
) -> SolverResult:
    """Minimise 0.5*||r(x)||^2 within [lower, upper]; `fun(x, jac)` returns (r, J or None).

    `jacobian_at_trial`: `fun(x, True)` returns the very residuals of `fun(x, False)` with J (a fixed-step
    simulator), so a trial point is evaluated with its Jacobian and, accepted, needs no second simulation;
    after a rejected step (the next trial, closer in, is often rejected too) by its residuals only. Otherwise
    (a variable-step integrator carrying sensitivities takes other steps than one without) the costs compared
    are always those of residual-only evaluations and J is taken separately.
    """
    x = np.clip(np.asarray(x0, dtype=float), lower, upper)
    try:
        r, J = fun(x, True)
        if not jacobian_at_trial:
            r, _ = fun(x, False)
    except RuntimeError as err:
        raise ComputationError(f"simulation failed at the starting point: {str(err).splitlines()[-1]}") from err
    cost = 0.5 * float(r @ r)
    lam, nu = lam0, 2.0
    history: list[dict] = []
    status = "max_iterations"
    for it in range(1, max_iter + 1):
        g = J.T @ r
        H = J.T @ J
        free = ~(((x <= lower) & (g > 0)) | ((x >= upper) & (g < 0)))  # bound-active coordinates stay put
        if np.max(np.abs(g[free]), initial=0.0) <= gtol * max(1.0, cost):
            status = "converged: gradient"
            break
        d = np.maximum(np.diag(H), 1e-12 * max(1.0, np.max(np.diag(H))))
        step = np.zeros_like(x)
        Hf = H[np.ix_(free, free)] + lam * np.diag(d[free])
        step[free] = -np.linalg.solve(Hf, g[free])
        trial = np.clip(x + step, lower, upper)
        step = trial - x
        predicted = -(g @ step + 0.5 * step @ H @ step)
        with_jac = jacobian_at_trial and (not history or history[-1]["accepted"])
        try:
            r_new, J_new = fun(trial, with_jac)
            new_cost = 0.5 * float(r_new @ r_new)
        except RuntimeError:
            new_cost = np.inf
        rho = (cost - new_cost) / predicted if predicted > 0 else -1.0
        accepted = bool(rho > 1e-4 and np.isfinite(new_cost))
        entry = {"iteration": it, "cost": cost, "trial_cost": new_cost, "lambda": lam, "rho": rho,
                 "step_inf": float(np.max(np.abs(step), initial=0.0)), "accepted": accepted}
        history.append(entry)
        if log:
            log(entry)
        if accepted:
            # residuals are scaled by the noise level, so a cost change of 1e-4 is statistically nothing
            small_f = (cost - new_cost) <= max(ftol * cost, ftol_abs)
            small_x = np.max(np.abs(step), initial=0.0) <= xtol * (1.0 + np.max(np.abs(x), initial=0.0))
            x = trial
            # without `jacobian_at_trial` the cost stays the one of the residual-only evaluation: a variable-step
            # integrator carrying sensitivities takes other steps, and comparing the costs of the two paths would
            # compare their noise
            J = J_new if with_jac else fun(x, True)[1]
            r, cost = r_new, new_cost
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            if small_f or small_x:
                status = "converged: " + ("cost change" if small_f else "step size")
                break
        else:
            if 0 <= predicted <= max(ftol * cost, ftol_abs):
                status = "converged: predicted decrease below tolerance"
                break
            lam *= nu
            nu *= 2.0
            if lam > 1e12:
                status = "damping exhausted (no descent step found)"
                break
    converged = status.startswith("converged")
    if not converged and raise_on_failure:
        raise NotConvergedError(status, x, cost, names)
    return SolverResult(x, cost, len(history), status, converged, r, J, tuple(history))


class _Evaluations:
    """The last evaluation of `fun`, so that IPOPT's residual and Jacobian requests at one point cost one
    simulation with sensitivities; counts the calls of `fun` by kind."""

    def __init__(self, fun: Callable[[np.ndarray, bool], tuple[np.ndarray, np.ndarray | None]], m: int):
        self.fun, self.m = fun, m
        self.x: np.ndarray | None = None
        self.r = self.J = None
        self.calls = {"residuals": 0, "jacobian": 0}

    def get(self, x: np.ndarray, jac: bool) -> tuple[np.ndarray, np.ndarray | None]:
        if self.x is None or not np.array_equal(x, self.x) or (jac and self.J is None):
            self.calls["jacobian" if jac else "residuals"] += 1
            try:
                r, J = self.fun(x, jac)
            except RuntimeError:
                # a failed simulation at a trial point: IPOPT sees a non-finite objective and shortens the step
                r, J = np.full(self.m, np.nan), None
            self.x, self.r = x.copy(), np.asarray(r, dtype=float)
            self.J = None if J is None else np.asarray(J, dtype=float)
        return self.r, self.J


class _Callback(ca.Callback):
    """A dense function of x (n) with extra inputs that CasADi's Jacobian signature adds (nominal outputs),
    evaluated by `value(x)`; `jacobian(*symbols)` gives the blocks of its Jacobian, or it has none."""

    def __init__(self, name: str, shapes_in: list[tuple[int, int]], shape_out: tuple[int, int],
                 value: Callable[[np.ndarray], np.ndarray], jacobian: Callable | None = None):
        ca.Callback.__init__(self)
        self.shapes_in, self.shape_out, self.value, self.jacobian = shapes_in, shape_out, value, jacobian
        self.construct(name, {})

    def get_n_in(self) -> int:
        return len(self.shapes_in)

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(*self.shapes_in[i])

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(*self.shape_out)

    def eval(self, arg):
        return [self.value(np.asarray(arg[0], dtype=float).ravel())]

    def has_jacobian(self) -> bool:
        return self.jacobian is not None

    def get_jacobian(self, name, inames, onames, opts):
        syms = [ca.MX.sym(n, *shape) for n, shape in zip(inames, [*self.shapes_in, self.shape_out], strict=True)]
        return ca.Function(name, syms, self.jacobian(*syms), inames, onames, opts)


def _gauss_newton_cost(evals: _Evaluations, n: int) -> list[_Callback]:
    """Callbacks for f = 0.5 ||r||^2: its value, its gradient J'r as f's Jacobian, and J'J as the gradient's
    Jacobian, so the Hessian CasADi gives IPOPT is exactly the Gauss-Newton one (the residual-curvature term
    dropped). All of size n: no residual-sized object enters CasADi's graph. The cost callback is the last."""

    def cost(x):
        r = evals.get(x, False)[0]
        return 0.5 * float(r @ r)

    def gradient(x):
        r, J = evals.get(x, True)
        return np.full((1, n), np.nan) if J is None else (J.T @ r).reshape(1, n)

    def hessian(x):
        J = evals.get(x, True)[1]
        return np.full((n, n), np.nan) if J is None else J.T @ J

    hess = _Callback("gauss_newton_hessian", [(n, 1), (1, 1)], (n, n), hessian)
    grad = _Callback("gradient", [(n, 1), (1, 1)], (1, n), gradient,
                     lambda x, f, g: [hess(x, f), ca.MX(n, 1)])  # d grad/dx = J'J, d grad/d f = 0
    return [hess, grad, _Callback("cost", [(n, 1)], (1, 1), cost, lambda x, f: [grad(x, f)])]


#: IPOPT's return statuses that are a solution (the "acceptable" one: its looser tolerances held for
#: `acceptable_iter` iterations in a row)
IPOPT_SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def ipopt_gauss_newton(
    fun: Callable[[np.ndarray, bool], tuple[np.ndarray, np.ndarray | None]],
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    max_iter: int = 100,
    tol: float = 1e-8,
    names: tuple[str, ...] = (),
    raise_on_failure: bool = True,
    verbose: bool = False,
    ipopt_options: dict | None = None,
) -> SolverResult:
    """Minimise 0.5*||r(x)||^2 within [lower, upper] by IPOPT with the exact Gauss-Newton Hessian J'J.

    `fun(x, jac)` returns (r, J or None), as for `levenberg_marquardt`. IPOPT is silent unless `verbose`;
    `ipopt_options` are passed to it as they are (e.g. {"mu_strategy": "adaptive"}). The result's `status` is
    "converged: <IPOPT return status>"; a run that IPOPT does not report solved raises `NotConvergedError`
    with IPOPT's status and the last iterate (or is returned with `converged=False`).
    """
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    x = np.clip(np.asarray(x0, dtype=float), lo, hi)
    try:
        r0, J0 = fun(x, True)
    except RuntimeError as err:
        raise ComputationError(f"simulation failed at the starting point: {str(err).splitlines()[-1]}") from err
    evals = _Evaluations(fun, len(np.asarray(r0)))
    evals.x, evals.r, evals.J = x.copy(), np.asarray(r0, dtype=float), np.asarray(J0, dtype=float)
    callbacks = _gauss_newton_cost(evals, len(x))  # kept referenced while IPOPT runs
    sym = ca.MX.sym("x", len(x))
    # a failed simulation is an expected event at a trial point: CasADi's warning about it only with `verbose`
    opts = {"print_time": verbose, "show_eval_warnings": verbose,
            "ipopt": {"print_level": 5 if verbose else 0, "sb": "yes", "max_iter": int(max_iter),
                      "tol": float(tol), **(ipopt_options or {})}}
    solver = ca.nlpsol("gauss_newton", "ipopt", {"x": sym, "f": callbacks[-1](sym)}, opts)
    sol = solver(x0=x, lbx=lo, ubx=hi)
    stats = solver.stats()
    ipopt_status = str(stats.get("return_status", "unknown"))
    # IPOPT may relax the bounds by a relative 1e-8: the estimate stays inside the box
    x = np.clip(np.asarray(sol["x"], dtype=float).ravel(), lo, hi)
    r, J = evals.get(x, True)
    cost = 0.5 * float(r @ r)
    it = stats.get("iterations", {})
    history = tuple(
        {"iteration": k, "cost": float(obj), "inf_du": float(du), "mu": float(mu), "alpha_pr": float(a),
         "step_inf": float(d)}
        for k, (obj, du, mu, a, d) in enumerate(zip(it.get("obj", ()), it.get("inf_du", ()), it.get("mu", ()),
                                                    it.get("alpha_pr", ()), it.get("d_norm", ()), strict=True))
    )
    converged = ipopt_status in IPOPT_SOLVED and np.isfinite(cost)
    if not converged and raise_on_failure:
        raise NotConvergedError(ipopt_status, x, cost, names)
    status = f"converged: {ipopt_status}" if converged else ipopt_status
    return SolverResult(x, cost, int(stats.get("iter_count", len(history))), status, converged, r, J, history)
