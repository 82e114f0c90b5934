"""Trim: the steady operating point of the nonlinear DAE at a given supply pressure, load, rod position, leakage,
oil temperature and fault severities.

The unknowns are the states, the algebraic variables and the position command; the equations are x' = 0,
g = 0 and "rod position = the requested position". Solving for the command (rather than fixing it) makes the
trim exact for a proportional controller too, and for a PI law it lands the integrator on the current that holds
the load, which is how the real loop settles. States that do not take part in an equilibrium are *frozen* at
their given value and their equations dropped: the seal-wear state (its rate is zero at rest, so its row of the
Jacobian vanishes) and pure accumulators (sliding distance) that no equation reads. The controller's dead-band
and the Coulomb friction are set to zero for the analysis (`SMALL_SIGNAL_ZEROS`): inside the dead-band the loop
is open and at rest Coulomb friction sticks, both true but saying nothing about the servo; the small-signal
analysis is of the loop outside the dead-band, with viscous friction.

The solver is pseudo-transient continuation (Kelley & Keyes, SIAM J. Numer. Anal. 35, 1998): implicit-Euler
steps of growing length along the physical dynamics, which follow the closed loop to its equilibrium from the
model's own initial state and turn into Newton steps near it. It needs only the Jacobian CasADi gives, survives
the poor starting guess a loaded, leaking actuator presents to plain Newton, and fails cleanly (`ComputationError`)
when the loop has no equilibrium. A load at or beyond stall is refused up front (`BadInputError`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from bench_data.errors import BadInputError, ComputationError
from workbench.linear import roles
from workbench.linear.linearize import DAE, Point, state_scales
from workbench.linear.spec import BAR, LPM, OperatingPoint

DEFAULT_RETURN_PRESSURE = 5.0 * BAR  # Pa absolute; typical aircraft return line (plausible estimate)
LEAK_REFERENCE_DP = 270.0 * BAR  # Pa; the seed's leakage is quoted at a 270 bar drop (seed section 5.3)
LEAK_REFERENCE_TEMPERATURE = 313.15  # K (40 degC), where the leak flow of a gap is quoted
MIN_GAP = 1e-7  # m: the gap taken for "no leakage" (0.1 um passes ~1e-6 of the healthy seal's 0.1 L/min)
MAX_GAP = 1e-3  # m
#: parameter roles zeroed for the small-signal analysis, and why
SMALL_SIGNAL_ZEROS = {
    "deadband": "inside the dead-band the loop is open; the analysis is of the loop outside it",
    "coulomb_friction": "Coulomb friction has no small-signal gain at rest (its smoothed slope at zero speed is "
    "a numerical artefact); viscous friction is kept",
}
FROZEN_RATE = 1e-9  # 1/s: a state whose own rate sensitivity is below this (time constant > 30 years) is frozen


@dataclass(frozen=True)
class TrimPoint:
    """A solved equilibrium: values of x, z, u, p (SI), what was frozen, and how well it converged."""

    op: OperatingPoint
    x: np.ndarray
    z: np.ndarray
    u: np.ndarray
    p: np.ndarray
    state_names: tuple[str, ...]
    alg_names: tuple[str, ...]
    input_names: tuple[str, ...]
    param_names: tuple[str, ...]
    frozen: tuple[str, ...]
    load_force: float  # N, positive resists extension
    stall_force: float  # N, extension stall A1*ps - A2*pr
    seal_gap: float | None  # m
    residual: float  # largest scaled residual at the solution
    iterations: int
    notes: tuple[str, ...] = field(default=())

    @property
    def point(self) -> Point:
        return Point(self.x, self.z, self.u, self.p)

    def state(self, name: str) -> float:
        return float(self.x[self.state_names.index(name)])

    def input(self, name: str) -> float:
        return float(self.u[self.input_names.index(name)])

    def param(self, name: str) -> float:
        return float(self.p[self.param_names.index(name)])


def _set_param(model: Any, p: np.ndarray, name: str, value: float) -> None:
    p[list(model.param_names).index(name)] = value


def stall_force(model: Any, p: np.ndarray, ps: float, pr: float) -> tuple[float, float]:
    """(extension stall, retraction stall) in N: the force with one chamber at supply and the other at return."""
    a1 = p[list(model.param_names).index(roles.param_name(model, "piston_area_1"))]
    a2 = p[list(model.param_names).index(roles.param_name(model, "piston_area_2"))]
    return float(a1 * ps - a2 * pr), float(a2 * ps - a1 * pr)


def _inputs(model: Any, op: OperatingPoint, load: float, pr: float) -> np.ndarray:
    """The input vector: the model's own defaults (mode solenoids, airspeed, ...) with `op` written in."""
    u = np.asarray(model.inputs(), float).copy() if hasattr(model, "inputs") else np.zeros(len(model.input_names))
    values = {
        "position_command": op.rod_position, "supply_pressure": op.supply_pressure, "return_pressure": pr,
        "load_force": load, "oil_temperature": op.oil_temperature, "restrictor_area": 0.0,
    }
    for role, value in values.items():
        k = roles.input_(model, role, required=role in ("position_command", "supply_pressure", "load_force"))
        if k >= 0:
            u[k] = value
    return u


def load_force(model: Any, p: np.ndarray, op: OperatingPoint, pr: float) -> tuple[float, float]:
    """(load force N, extension stall N); a load at or beyond stall has no equilibrium and is refused."""
    ext, ret = stall_force(model, p, op.supply_pressure, pr)
    if op.load_fraction is not None:
        if not -1.0 < op.load_fraction < 1.0:
            raise BadInputError(
                "load", f"{100 * op.load_fraction:g} % is at or beyond stall: no equilibrium exists"
            )
        force = op.load_fraction * (ext if op.load_fraction >= 0 else ret)
    else:
        force = float(op.load_force or 0.0)
    if not -ret < force < ext:
        raise BadInputError(
            "load", f"{force:.6g} N is at or beyond stall ({ext:.6g} N extending, {ret:.6g} N retracting at "
            f"ps={op.supply_pressure / BAR:g} bar): no equilibrium exists"
        )
    return force, ext


def apply_operating_point(
    model: Any, params: Any, op: OperatingPoint
) -> tuple[np.ndarray, float | None, list[str]]:
    """Parameter vector for `op`: seal gap from the leakage, fault severities, dead-band off. Returns notes too."""
    p = roles.param_vector(model, params).copy()
    notes: list[str] = []
    for name, severity in op.faults.items():
        if name not in model.param_names:
            raise BadInputError(name, "no such fault parameter in the model")
        if hasattr(params, "replace") and hasattr(params, "spec"):
            params.replace(**{name: severity})  # the parameter table's bounds check (BadInputError)
        _set_param(model, p, name, severity)
    for role, why in SMALL_SIGNAL_ZEROS.items():
        for name in roles.param_names(model, role):
            if p[list(model.param_names).index(name)] != 0.0:
                _set_param(model, p, name, 0.0)
                notes.append(f"{name} set to zero: {why}")
    gap = op.seal_gap
    if op.leak_flow is not None:
        gap = seal_gap_for_flow(model, params, p, op.leak_flow)
    gap_param = roles.param_name(model, "seal_gap", required=False)
    if gap is not None and gap_param is not None:
        _set_param(model, p, gap_param, gap)
    return p, gap, notes


def seal_gap_for_flow(model: Any, params: Any, p: np.ndarray, flow: float) -> float:
    """Seal gap h_leak (m) through which the model's own leak path (Eq. 5) passes `flow` (m^3/s) under a
    270 bar drop at 40 degC, by Brent's method on log(h) (the flow rises monotonically with the gap).

    A flow below what the tightest gap passes (MIN_GAP) means "no leakage" and gives MIN_GAP.
    """
    from scipy.optimize import brentq

    leak = _leak_flow_of_gap(model, p)
    lo, hi = np.log(MIN_GAP), np.log(MAX_GAP)
    if flow <= leak(lo):
        return MIN_GAP  # "no leakage": a tight gap passing a negligible flow, not a singular h = 0
    top = leak(hi)
    if not flow < top:
        raise BadInputError(
            "leak", f"{flow / LPM:g} L/min at 270 bar is beyond the seal model's range (< {top / LPM:.3g} L/min)"
        )
    return float(np.exp(brentq(lambda log_h: leak(log_h) - flow, lo, hi, xtol=1e-12, rtol=1e-12)))


def leak_flow_at_reference(model: Any, p: np.ndarray) -> float:
    """Leak flow (m^3/s) of the seal gap in `p` under the 270 bar, 40 degC reference condition."""
    gap = p[list(model.param_names).index(roles.param_name(model, "seal_gap"))]
    return _leak_flow_of_gap(model, p)(np.log(gap))


def _leak_flow_of_gap(model: Any, p: np.ndarray):
    """log(h) -> |leak flow| at the reference condition, from the model's leak-flow output with z solved."""
    dae = DAE.of(model)
    k_gap = list(model.param_names).index(roles.param_name(model, "seal_gap"))
    k_leak = roles.output(model, "leak_flow")
    x = np.zeros(len(model.state_names))
    x[roles.state(model, "p1")] = DEFAULT_RETURN_PRESSURE + LEAK_REFERENCE_DP
    x[roles.state(model, "p2")] = DEFAULT_RETURN_PRESSURE
    u = _reference_inputs(model)
    g = ca.Function("g", [dae.z, dae.x, dae.u, dae.p], [dae.alg])
    solver = ca.rootfinder("leak_gap", "newton", g, {"error_on_fail": False, "max_iter": 200})
    out = ca.Function("h", [dae.x, dae.z, dae.u, dae.p], [dae.y[k_leak]])

    def leak(log_h: float) -> float:
        q = p.copy()
        q[k_gap] = np.exp(log_h)
        z = np.array(solver(np.zeros(dae.z.numel()), x, u, q).full()).ravel() if dae.z.numel() else np.zeros(0)
        return abs(float(out(x, z, u, q)))

    return leak


def _reference_inputs(model: Any) -> np.ndarray:
    u = np.asarray(model.inputs(), float).copy() if hasattr(model, "inputs") else np.zeros(len(model.input_names))
    u[roles.input_(model, "supply_pressure")] = DEFAULT_RETURN_PRESSURE + LEAK_REFERENCE_DP
    u[roles.input_(model, "oil_temperature")] = LEAK_REFERENCE_TEMPERATURE
    k = roles.input_(model, "return_pressure", required=False)
    if k >= 0:
        u[k] = DEFAULT_RETURN_PRESSURE
    return u


def _newton_alg(g: ca.Function, z0: np.ndarray, *args: np.ndarray) -> np.ndarray:
    """Solve g(z, ...) = 0 for z by CasADi's Newton rootfinder."""
    solver = ca.rootfinder("trim_alg", "newton", g, {"error_on_fail": False, "max_iter": 200})
    return np.array(solver(z0, *args).full(), dtype=float).ravel()


def _initial_guess(model: Any, params: Any, p: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The model's own initial state for `u` (in SI), with z made consistent."""
    dae = DAE.of(model)
    init = model.initial_state(p, u) if hasattr(model, "initial_state") else np.zeros(len(model.state_names))
    if isinstance(init, tuple):
        x0 = np.asarray(init[0], float).ravel()
        z0 = np.asarray(init[1], float).ravel() if len(init) > 1 else np.zeros(dae.z.numel())
    else:
        x0, z0 = np.asarray(init, float).ravel(), np.zeros(dae.z.numel())
    x0 = x0 * state_scales(model)
    if dae.z.numel():
        g = ca.Function("g", [dae.z, dae.x, dae.u, dae.p], [dae.alg])
        z0 = _newton_alg(g, z0, x0, u, p)
    return x0, z0


@dataclass
class _Problem:
    """Residual R(w) in the unknowns w = [x_free; z] (+ the command when the rod position is imposed)."""

    fun: ca.Function  # w -> (R, dR/dw)
    differential: np.ndarray  # True for rows that are time derivatives (pseudo-transient mass matrix)
    free: list[int]
    nz: int


def _problem(
    model: Any, x_fixed: np.ndarray, u: np.ndarray, p: np.ndarray, frozen: list[int], target: float | None
) -> _Problem:
    """R = [x'_free; g] with the command fixed, or with `target` also [x'_free; g; x_rod - target] with the
    command unknown (an index-raising constraint: solved by Newton from a settled state, not by time-stepping)."""
    dae = DAE.of(model)
    nx, nz = len(dae.state_names), dae.z.numel()
    free = [i for i in range(nx) if i not in frozen]
    k_cmd = roles.input_(model, "position_command")
    w = ca.SX.sym("w", len(free) + nz + (target is not None))
    x = ca.vertcat(*[w[free.index(i)] if i in free else ca.SX(float(x_fixed[i])) for i in range(nx)])
    z = w[len(free):len(free) + nz]
    uu = [ca.SX(float(v)) for v in u]
    if target is not None:
        uu[k_cmd] = w[-1]
    f = ca.Function("f", [dae.x, dae.z, dae.u, dae.p], [dae.ode, dae.alg, dae.y])
    ode, alg, y = f(x, z, ca.vertcat(*uu), ca.DM(p))
    rows = [*(ode[i] for i in free), alg]
    if target is not None:
        rows.append(y[roles.output(model, "rod_position_true")] - target)
    res = ca.vertcat(*rows)
    fun = ca.Function("trim_residual", [w], [res, ca.jacobian(res, w)])
    differential = np.r_[np.ones(len(free), bool), np.zeros(nz + (target is not None), bool)]
    return _Problem(fun, differential, free, nz)


def _frozen_states(model: Any, x0: np.ndarray, z0: np.ndarray, u: np.ndarray, p: np.ndarray) -> list[int]:
    """States that take no part in an equilibrium: a negligible own rate, or read by no equation."""
    dae = DAE.of(model)
    jac = ca.jacobian(ca.vertcat(dae.ode, dae.alg), dae.x)
    read = np.array(jac.sparsity()).astype(bool).any(axis=0)  # structural: does any equation read state i?
    J = np.array(ca.Function("jx", [dae.x, dae.z, dae.u, dae.p], [jac])(x0, z0, u, p).full())
    nx = len(dae.state_names)
    scale = _scales(x0)
    frozen = []
    for i in range(nx):
        rate = np.sum(np.abs(J[i]) * scale) / scale[i]  # numerical: the wear rate vanishes at rest
        unread = not read[i]
        if rate < FROZEN_RATE or unread:
            frozen.append(i)
    gap_state = roles.state(model, "seal_gap", required=False)
    if gap_state >= 0 and gap_state not in frozen:
        frozen.append(gap_state)
    return sorted(frozen)


def _scales(w: np.ndarray) -> np.ndarray:
    return np.maximum(np.abs(w), 1e-6)


def _ptc(
    problem: _Problem, w0: np.ndarray, h0: float = 1e-5, max_iter: int = 400, tol: float = 1e-11
) -> tuple[np.ndarray, float, int]:
    """Pseudo-transient continuation: implicit-Euler steps (M/h - J) dw = R, h doubling per accepted step.

    Geometric growth (rather than residual-ratio control) lets the step follow a physical transient, during
    which the residual rises (the rod accelerates before the loop catches it), and turns into Newton once h
    exceeds the slowest time constant. h0 = inf is plain Newton. The default first step (10 us) is below the
    fastest servo-valve time constants. A step that produces a non-finite residual is retried 4x shorter.
    """
    w, h = w0.copy(), h0
    scale = _scales(w0)

    def evaluate(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, j = problem.fun(v)
        return np.array(r.full()).ravel(), np.array(j.full())

    def scaled(r: np.ndarray, j: np.ndarray) -> float:
        row = np.abs(j) @ scale + 1e-300  # how much each row moves per scaled unit of the unknowns
        return float(np.max(np.abs(r) / row)) if r.size else 0.0

    r, j = evaluate(w)
    norm = scaled(r, j)
    if norm < tol:
        return w, norm, 0
    for it in range(1, max_iter + 1):
        lhs = np.diag(problem.differential / h) - j
        try:
            dw = np.linalg.solve(lhs, r)
        except np.linalg.LinAlgError:
            dw = np.linalg.lstsq(lhs, r, rcond=None)[0]
        r_new, j_new = evaluate(w + dw)
        if not (np.all(np.isfinite(r_new)) and np.all(np.isfinite(j_new))):
            h = 0.25 * min(h, 1e8)
            if h < 1e-12:
                break
            continue
        w, r, j = w + dw, r_new, j_new
        norm = scaled(r, j)
        h = min(2.0 * h, 1e12)
        if norm < tol:
            return w, norm, it
    raise ComputationError(f"trim did not converge (scaled residual {norm:.2e} after {max_iter} steps)")


def trim(model: Any, params: Any, op: OperatingPoint, *, guess: TrimPoint | None = None) -> TrimPoint:
    """The equilibrium of `model` with `params` at `op` (a `TrimPoint`).

    `guess` (a nearby trim, as in a sweep) replaces the model's initial state as the starting point.
    Raises `BadInputError` for a load at or beyond stall or an unknown fault name, `ComputationError` when the
    solver finds no equilibrium.
    """
    p, gap, notes = apply_operating_point(model, params, op)
    names = list(model.param_names)
    if "stroke_half" in names:  # no equilibrium exists beyond the end stops: bad input, not a failed solve
        half = float(p[names.index("stroke_half")])
        if not abs(op.rod_position) < half:
            raise BadInputError("x", f"rod position {op.rod_position * 1e3:g} mm is at or beyond the stroke "
                                     f"(+-{half * 1e3:g} mm from mid-stroke)")
    pr = DEFAULT_RETURN_PRESSURE if op.return_pressure is None else op.return_pressure
    if not pr < op.supply_pressure:
        raise BadInputError("pr", "return pressure must be below supply pressure")
    force, ext = load_force(model, p, op, pr)
    u = _inputs(model, op, force, pr)
    if guess is not None and guess.x.size == len(model.state_names):
        x0, z0 = guess.x.copy(), guess.z.copy()
    else:
        x0, z0 = _start(model, params, p, u)
    gap_state = roles.state(model, "seal_gap", required=False)
    if gap_state >= 0 and gap is not None:
        x0[gap_state] = gap
    frozen = _frozen_states(model, x0, z0, u, p)
    try:
        x, z, u, residual, iterations = _solve(model, x0, z0, u, p, frozen, op.rod_position)
    except ComputationError as err:
        raise ComputationError(f"no equilibrium found at {_where(op)}: {err}") from None
    _check_physical(model, x, op, pr)
    return TrimPoint(
        op=op, x=x, z=z, u=u, p=p, state_names=tuple(model.state_names), alg_names=tuple(model.alg_names),
        input_names=tuple(model.input_names), param_names=tuple(model.param_names),
        frozen=tuple(model.state_names[i] for i in frozen), load_force=force, stall_force=ext, seal_gap=gap,
        residual=residual, iterations=iterations, notes=tuple(notes),
    )


def _start(model: Any, params: Any, p: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The model's initial state at `u`; if the model cannot find one there, its unloaded one (the
    pseudo-transient then follows the rod as the load comes on)."""
    try:
        return _initial_guess(model, params, p, u)
    except ComputationError:
        unloaded = u.copy()
        unloaded[roles.input_(model, "load_force")] = 0.0
        return _initial_guess(model, params, p, unloaded)


def _solve(
    model: Any, x0: np.ndarray, z0: np.ndarray, u: np.ndarray, p: np.ndarray, frozen: list[int], target: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, int]:
    """(x, z, u with the holding command, residual, iterations) of the equilibrium with the rod at `target`."""
    k_cmd = roles.input_(model, "position_command")
    # 1: follow the closed loop with the command at the requested position until it settles
    settle = _problem(model, x0, u, p, frozen, None)
    w, _, it1 = _ptc(settle, np.r_[x0[settle.free], z0])
    # 2: Newton on the command so that the rod sits exactly there (a no-op for an integrating controller)
    exact = _problem(model, x0, u, p, frozen, target)
    w, residual, it2 = _ptc(exact, np.r_[w, u[k_cmd]], h0=np.inf, max_iter=50)
    x = x0.copy()
    x[exact.free] = w[: len(exact.free)]
    z = w[len(exact.free): len(exact.free) + exact.nz]
    u = u.copy()
    u[k_cmd] = w[-1]
    return x, z, u, residual, it1 + it2


def _where(op: OperatingPoint) -> str:
    load = f"{100 * op.load_fraction:g} % stall" if op.load_fraction is not None else f"{op.load_force or 0:g} N"
    return f"ps={op.supply_pressure / BAR:g} bar, load={load}, x={op.rod_position * 1e3:g} mm"


def _check_physical(model: Any, x: np.ndarray, op: OperatingPoint, pr: float) -> None:
    """An equilibrium with chamber pressures far outside [return, supply] is a numerical artefact."""
    margin = 0.05 * (op.supply_pressure - pr)
    for role in ("p1", "p2"):
        value = x[roles.state(model, role)]
        if not pr - margin <= value <= op.supply_pressure + margin:
            raise ComputationError(
                f"trim found no physical equilibrium: {role} = {value / BAR:.4g} bar outside "
                f"[{pr / BAR:g}, {op.supply_pressure / BAR:g}] bar"
            )
