"""Static operating points of the model: solve for some states with others held (blocked ports, a rod moving at
a set velocity, a fixed spool) using the model's own equations.

`partial_steady_state` is what the static physics checks need (e.g. the blocked-port pressures for a given spool
position: free = p1, p2; equations = d(p1)/dt = d(p2)/dt = 0), and is also handy for trimming sub-systems.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from bench_data.errors import ComputationError


def partial_steady_state(model, params, u: np.ndarray, x_base: np.ndarray, free: Sequence[str],
                         equations: Sequence[str], fixed_si: Mapping[str, float] | None = None,
                         z_base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Solve d(state)/dt = 0 for every state in `equations` and alg = 0, for the states in `free` and all
    algebraic variables, with the other states at `x_base` (scaled) except `fixed_si` (SI values by name).
    A free state named in `fixed_si` starts Newton from that value (a guess). Returns (x, z) scaled. Needs
    len(free) == len(equations). Near-vacuum chamber pressures make the pressure equations flat (the entrained
    air softens the oil), so give pressure guesses on the right side of the root when far from it."""
    if len(free) != len(equations):
        raise ValueError("need as many free states as equations")
    pv = params.values if hasattr(params, "values") else np.asarray(params, dtype=float)
    x_base = np.array(x_base, dtype=float)
    for name, value in (fixed_si or {}).items():
        k = model.state_index(name)
        x_base[k] = value / model.state_scales[k]
    free_idx = [model.state_index(n) for n in free]
    eq_idx = [model.state_index(n) for n in equations]
    w = ca.SX.sym("w", len(free_idx) + model.z.numel())
    x_expr = ca.SX(ca.DM(x_base))
    for j, k in enumerate(free_idx):
        x_expr[k] = w[j]
    z_expr = w[len(free_idx):]
    ode = model.f_ode(x_expr, z_expr, u, pv)
    alg = model.f_alg(x_expr, z_expr, u, pv)
    res = ca.vertcat(*[ode[k] for k in eq_idx], alg)
    g = ca.Function("g", [w], [res])
    z0 = np.zeros(model.z.numel()) if z_base is None else np.asarray(z_base, dtype=float)
    sol = robust_root(g, np.concatenate([x_base[free_idx], z0]), "partial_steady_state")
    x = x_base.copy()
    x[free_idx] = sol[: len(free_idx)]
    return x, sol[len(free_idx):]


def robust_root(g: ca.Function, w0: np.ndarray, where: str, args: tuple = (), tol: float = 1e-9) -> np.ndarray:
    """Root of g(w, *args) = 0: plain Newton first (fast near a good guess), then KINSOL with a line search
    (orifice square-root laws make undamped Newton overshoot from a poor guess). ComputationError if neither
    reaches max|g| < tol."""
    attempts = (("newton", {"abstol": 1e-12, "max_iter": 100}),
                ("kinsol", {"strategy": "linesearch", "abstol": 1e-12, "max_iter": 1000, "print_level": 0}))
    for plugin, opts in attempts:
        rf = ca.rootfinder(f"{where}_{plugin}", plugin, g, {**opts, "error_on_fail": False})
        w = np.asarray(rf(w0, *args)).ravel()
        if np.all(np.isfinite(w)) and np.max(np.abs(np.asarray(g(w, *args)).ravel()), initial=0.0) < tol:
            return w
    raise ComputationError(f"{where}: Newton did not converge from the initial guess")
