"""Bounded Levenberg-Marquardt (Gauss-Newton Hessian J'J) for small-parameter, many-residual problems.

Chosen over IPOPT with a Gauss-Newton Hessian because the problem has at most a few dozen unknowns and the cost
is all in the simulations: LM needs one Jacobian per accepted step and only residuals for rejected trial steps,
and the box constraints are handled by projecting the step (the parameters rarely reach the tolerance box).

The damping follows Nielsen's rule (lambda scaled by max(1/3, 1 - (2 rho - 1)^3) on success, doubled growth on
failure) on Marquardt's diagonal scaling. A solver that does not converge raises `ComputationError` with the
status and the last iterate; it is never silently accepted.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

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
) -> SolverResult:
    """Minimise 0.5*||r(x)||^2 within [lower, upper]; `fun(x, jac)` returns (r, J or None)."""
    x = np.clip(np.asarray(x0, dtype=float), lower, upper)
    try:
        _, J = fun(x, True)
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
        try:
            r_new, _ = fun(trial, False)
            new_cost = 0.5 * float(r_new @ r_new)
        except RuntimeError:
            new_cost = np.inf
        rho = (cost - new_cost) / predicted if predicted > 0 else -1.0
        entry = {"iteration": it, "cost": cost, "trial_cost": new_cost, "lambda": lam, "rho": rho,
                 "step_inf": float(np.max(np.abs(step), initial=0.0))}
        history.append(entry)
        if log:
            log(entry)
        if rho > 1e-4 and np.isfinite(new_cost):
            # residuals are scaled by the noise level, so a cost change of 1e-4 is statistically nothing
            small_f = (cost - new_cost) <= max(ftol * cost, ftol_abs)
            small_x = np.max(np.abs(step), initial=0.0) <= xtol * (1.0 + np.max(np.abs(x), initial=0.0))
            x = trial
            # the cost stays the one of the residual-only evaluation: a variable-step integrator carrying
            # sensitivities takes other steps, and comparing costs of the two paths would compare their noise
            _, J = fun(x, True)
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
