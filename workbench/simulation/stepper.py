"""The fixed-step implicit stepper: one step of a stiffly accurate diagonally implicit Runge-Kutta scheme on a
semi-explicit DAE, written in CasADi SX, shared by the simulation's fixed-step runner
(`integrators.run_fixed_step`, simplified Newton on a factorised iteration matrix) and the identification's
fixed-step engine (`identification.simulator.Simulator`, full Newton through a CasADi rootfinder, derivatives by
the implicit-function theorem).

A step from (x0, z0) with inputs linear over the step (u0 at its start, u1 at its end) solves, stage by stage,

    x_i = x0 + h * sum_j a_ij f(x_j, z_j, u_i),   0 = g(x_i, z_i, u_i),   u_i = u0 + c_i (u1 - u0)

for the implicit stages (a_ii > 0); an explicit first stage (a_11 = 0, ESDIRK) is the step's start. The schemes
are stiffly accurate: the last stage is the step's result.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from bench_data.errors import BadInputError

_GAMMA = 1.0 - 1.0 / np.sqrt(2.0)
#: Butcher tableaus (A, c) of stiffly accurate DIRK schemes: the last stage is the step's result.
TABLEAUS = {
    # Alexander's SDIRK2: L-stable, order 2 (Hairer & Wanner, Solving ODEs II, IV.6).
    "sdirk2": (((_GAMMA, 0.0), (1.0 - _GAMMA, _GAMMA)), (_GAMMA, 1.0)),
    # Trapezoid as an ESDIRK (first stage explicit): A-stable but not L-stable, order 2.
    "trapezoid": (((0.0, 0.0), (0.5, 0.5)), (0.0, 1.0)),
    # Implicit Euler: L-stable, order 1.
    "euler": (((1.0,),), (1.0,)),
}
FIXED_SCHEMES = tuple(TABLEAUS)

#: f(x, z, u, p) -> SX: the DAE's right-hand side (ode) or algebraic residual (alg)
DAEFunction = Callable[[ca.SX, ca.SX, ca.SX, ca.SX], ca.SX]
#: solve(R, w_start, u_i) -> w: the solution of the implicit stage's equations R(w) = 0 from w_start
StageSolver = Callable[[Callable[[ca.SX], ca.SX], ca.SX, ca.SX], ca.SX]


def check_scheme(scheme: str) -> None:
    """`BadInputError` naming `scheme` unless it is one of `FIXED_SCHEMES`."""
    if scheme not in TABLEAUS:
        raise BadInputError("scheme", f"unknown fixed-step scheme {scheme!r} (use {', '.join(FIXED_SCHEMES)})")


def dirk_step(ode: DAEFunction, alg: DAEFunction, nx: int, xz0: ca.SX, u0: ca.SX, u1: ca.SX, p: ca.SX, h: float,
              scheme: str, solve: StageSolver) -> ca.SX:
    """(x, z) at the end of one step of `h` seconds of `scheme` from `xz0` (SX), each implicit stage's equations
    solved by `solve` from the previous stage's value."""
    check_scheme(scheme)
    A, c = TABLEAUS[scheme]
    x0, z0 = xz0[:nx], xz0[nx:]
    w = xz0
    slopes: list[ca.SX] = []
    for i, ci in enumerate(c):
        ui = u0 + ci * (u1 - u0)
        if A[i][i] == 0.0:  # explicit first stage: the step's start
            slopes.append(ode(x0, z0, ui, p))
            continue
        row = A[i][: i + 1]
        if i > 0 and all(a == row[0] for a in row):
            # equal weights (trapezoid): x_i - x0 - h a (f_0 + ... + f_i), the form the identification's
            # fixed-step engine was written in (its fits are reproduced bit for bit)
            ha = h * row[0]
            before = slopes[:i]

            def residual(v: ca.SX, ui=ui, ha=ha, before=before) -> ca.SX:
                total = before[0]
                for f in before[1:]:
                    total = total + f
                return ca.vertcat(v[:nx] - x0 - ha * (total + ode(v[:nx], v[nx:], ui, p)),
                                  alg(v[:nx], v[nx:], ui, p))
        else:
            known = x0 + h * sum((A[i][j] * slopes[j] for j in range(i)), ca.SX.zeros(nx))
            gamma_h = h * A[i][i]

            def residual(v: ca.SX, known=known, ui=ui, gamma_h=gamma_h) -> ca.SX:
                return ca.vertcat(v[:nx] - known - gamma_h * ode(v[:nx], v[nx:], ui, p),
                                  alg(v[:nx], v[nx:], ui, p))

        w = solve(residual, w, ui)
        slopes.append(ode(w[:nx], w[nx:], ui, p))
    return w


def step_residual(ode: DAEFunction, alg: DAEFunction, nx: int, wa: ca.SX, ua: ca.SX, wb: ca.SX, ub: ca.SX,
                  p: ca.SX, h: float, scheme: str = "trapezoid") -> ca.SX:
    """The equations R(wb; wa, ua, ub, p) = 0 of one step from wa = (x, z) to wb of a scheme with a single
    implicit stage (trapezoid, implicit Euler), for a solver of its own (a rootfinder, whose derivatives follow
    by the implicit-function theorem)."""
    check_scheme(scheme)
    if sum(a[i] > 0.0 for i, a in enumerate(TABLEAUS[scheme][0])) != 1:
        raise BadInputError("scheme", f"{scheme!r} has more than one implicit stage")
    found: list[ca.SX] = []

    def capture(residual, _start, _ui):
        found.append(residual(wb))
        return wb

    dirk_step(ode, alg, nx, wa, ua, ub, p, h, scheme, capture)
    return found[0]


def _iteration_factors(M: ca.SX) -> tuple:
    """(row, col, V, R, beta, prinv, pc): a sparse QR factorisation of the iteration matrix M, equilibrated.

    Rows and columns are scaled to unit max-norm first (the Jacobian mixes very different units and the symbolic
    factorisation does not pivot); `casadi.qr_sparse` with an AMD ordering keeps the fill small (the EHSA
    Jacobian has ~5 entries per row).
    """
    n = M.size1()
    row = ca.vertcat(*(ca.mmax(ca.fabs(M[i, :])) for i in range(n)))
    Mr = M / ca.repmat(row, 1, n)
    col = ca.vertcat(*(ca.mmax(ca.fabs(Mr[:, j])) for j in range(n)))
    V, R, beta, prinv, pc = ca.qr_sparse(Mr / ca.repmat(col.T, n, 1), True)
    return row, col, V, R, beta, prinv, pc  # the permutations depend on the sparsity pattern only


def dirk_functions(model, h: float, scheme: str = "sdirk2", newton_iterations: int = 2
                   ) -> tuple[ca.Function, ca.Function]:
    """(factor, step) SX Functions of a fixed step of `h` seconds of a singly diagonally implicit scheme, with
    simplified Newton (`integrators.run_fixed_step`).

    factor: (xz, u, p) -> (row, col, V, R, beta), the factorised iteration matrix
    M = [[I - h g J_xx, -h g J_xz], [J_zx, J_zz]] at (xz, u); simplified Newton reuses it for every iteration
    and every stage of the step.
    step: (xz0, u0, u1, p, row, col, V, R, beta) -> (xz1, newton_update). Each implicit stage solves its stage
    equations and alg = 0 together by `newton_iterations` iterations from the previous stage's value;
    newton_update is the largest last correction relative to the (O(1)-scaled) state, a convergence diagnostic.
    """
    check_scheme(scheme)
    A, c = TABLEAUS[scheme]
    nx, nz, nu = model.x.numel(), model.z.numel(), model.u.numel()
    xz0 = ca.SX.sym("xz0", nx + nz)
    u0, u1 = ca.SX.sym("u0", nu), ca.SX.sym("u1", nu)
    p = model.p
    x0, z0 = xz0[:nx], xz0[nx:]
    gamma = max(A[i][i] for i in range(len(c)))  # the one implicit diagonal coefficient (SDIRK / ESDIRK)
    jac = ca.jacobian(ca.vertcat(model.f_ode(x0, z0, u0, p), model.f_alg(x0, z0, u0, p)), xz0)
    top = ca.horzcat(ca.SX.eye(nx), ca.SX(nx, nz)) - h * gamma * jac[:nx, :]
    *factors, prinv, pc = _iteration_factors(ca.vertcat(top, jac[nx:, :]))
    factor = ca.Function("ehsa_factor", [xz0, u0, p], factors)
    fs = [ca.SX.sym(f"f{k}", f.sparsity()) for k, f in enumerate(factors)]
    last_update = [ca.SX(0)]

    def simplified_newton(residual, w, _ui):
        row, col, V, R, beta = fs
        for _ in range(newton_iterations):
            dw = ca.qr_solve(residual(w) / row, V, R, beta, prinv, pc) / col
            last_update[0] = ca.mmax(ca.fabs(dw) / (ca.fabs(w) + 1.0))
            w = w - dw
        return w

    w = dirk_step(model.f_ode, model.f_alg, nx, xz0, u0, u1, p, h, scheme, simplified_newton)
    step = ca.Function("ehsa_dirk_step", [xz0, u0, u1, p, *fs], [w, last_update[0]])
    return factor, step
