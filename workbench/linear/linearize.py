"""Jacobians of the model's DAE at a trim point, with the algebraic variables eliminated, as `control.StateSpace`.

The DAE is  x' = f(x, z, u, p),  0 = g(x, z, u, p),  y = h(x, z, u, p).  At a point where g_z is regular the
implicit-function theorem gives dz = -g_z^-1 (g_x dx + g_u du), so

    A = f_x - f_z g_z^-1 g_x     B = f_u - f_z g_z^-1 g_u
    C = h_x - h_z g_z^-1 g_x     D = h_u - h_z g_z^-1 g_u.

Transfer functions between internal signals (coil current -> spool, spool -> pressure with the rod blocked) are
taken by *surgery* on the symbolic DAE before differentiating: a state can be *held* (replaced by its trim value,
its equation dropped: a blocked rod, a frozen wear state) or *driven* (replaced by a new input: the spool position
as an input of the actuator). States that the chosen inputs cannot reach, or that cannot reach the chosen
outputs, are then pruned structurally, so the result is the physical subsystem and not a realisation cluttered
with uncontrollable controller states.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import control as ct
import numpy as np

from bench_data.errors import ComputationError
from workbench.model.dae import SymbolicDAE, replace_states

#: The SI DAE of each model object, built once (models compare and hash by identity).
_SI_DAES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _si_dae_memo(model: Any) -> weakref.WeakKeyDictionary | None:
    """The memo, if `model` can be a key of it (hashable, weakly referable); else None (no memo)."""
    try:
        _ = model in _SI_DAES
    except (TypeError, NotImplementedError):  # CasADi's SX fields hash by raising NotImplementedError
        return None
    return _SI_DAES


@dataclass(frozen=True)
class DAE(SymbolicDAE):
    """The symbolic pieces of a model that the linear analysis uses (an `EHSAModel` or a reduced copy), SI."""

    @classmethod
    def of(cls, model: Any) -> DAE:
        """The model's DAE in SI states: a model that integrates scaled states (x_SI = state_scales * x, as
        `EHSAModel` does) is rewritten in SI, so every matrix and trim value of this package is SI."""
        if isinstance(model, DAE):
            return model
        memo = _si_dae_memo(model)
        if memo is not None and model in memo:
            return memo[model]
        x, ode, alg, y = model.x, model.ode, model.alg, model.y
        scales = getattr(model, "state_scales", None)
        if scales is not None and not np.all(np.asarray(scales) == 1.0):
            scales = np.asarray(scales, float)
            x = ca.SX.sym("x_si", model.x.numel())
            ode, alg, y = ca.substitute([ode, alg, y], [model.x], [x / ca.DM(scales)])
            ode = ode * ca.DM(scales)
        dae = cls(
            x, model.z, model.u, model.p, ode, alg, y,
            tuple(model.state_names), tuple(model.alg_names), tuple(model.input_names), tuple(model.output_names),
        )
        if memo is not None:
            memo[model] = dae
        return dae


def state_scales(model: Any) -> np.ndarray:
    """x_SI / x_model for every state (ones for a model that integrates SI states)."""
    scales = getattr(model, "state_scales", None)
    return np.ones(len(model.state_names)) if scales is None else np.asarray(scales, float)


@dataclass(frozen=True)
class Point:
    """Numeric values of x, z, u, p (SI) where a DAE is evaluated or linearised."""

    x: np.ndarray
    z: np.ndarray
    u: np.ndarray
    p: np.ndarray


def _columns(sym: ca.SX, keep: Sequence[int]) -> ca.SX:
    return ca.vertcat(*[sym[i] for i in keep]) if keep else ca.SX(0, 1)


def reduce(
    dae: DAE,
    point: Point,
    *,
    hold: Mapping[str, float | None] | Iterable[str] = (),
    drive: Mapping[str, str] | None = None,
) -> tuple[DAE, Point]:
    """Remove states from `dae`: `hold` states become constants, `drive` states become (new) inputs.

    `hold` maps state names to the value to hold (None: the value at `point`); a plain list holds at `point`.
    `drive` maps state names to input names; states mapped to the same name share one input, whose value at
    the returned point is that of the first of them. Equations of removed states are dropped. The surgery is
    `workbench.model.dae.replace_states`, shared with the identification's stage models.
    """
    hold = dict(hold) if isinstance(hold, Mapping) else {name: None for name in hold}
    drive = dict(drive or {})
    index = {n: i for i, n in enumerate(dae.state_names)}
    values = {n: float(point.x[index[n]] if v is None else v) for n, v in hold.items() if n in index}
    driven = {n: (drive[n], None) for n in dae.state_names if n in drive}  # new inputs in state order
    rep = replace_states(dae, hold={**hold, **values}, drive=driven)
    new_values: dict[str, float] = {}
    for name in dae.state_names:  # the first state driven by an input gives its value at the point
        if name in drive:
            new_values.setdefault(drive[name], float(point.x[index[name]]))
    keep = [i for i in range(len(dae.state_names)) if i not in rep.removed]
    reduced = DAE(
        _columns(dae.x, keep), dae.z, ca.vertcat(dae.u, *rep.inputs.values()),
        dae.p, _columns(ca.vertcat(*rep.ode), keep), ca.vertcat(*rep.alg) if rep.alg else dae.alg,
        ca.vertcat(*rep.y) if rep.y else dae.y,
        tuple(dae.state_names[i] for i in keep), dae.alg_names, (*dae.input_names, *rep.inputs), dae.output_names,
    )
    reduced_point = Point(
        np.asarray(point.x, float)[keep], point.z,
        np.concatenate([np.asarray(point.u, float), [new_values[n] for n in rep.inputs]]), point.p,
    )
    return reduced, reduced_point


def _jacobians(dae: DAE, point: Point) -> list[np.ndarray]:
    """f_x, f_z, f_u, g_x, g_z, g_u, h_x, h_z, h_u as dense arrays at `point`."""
    blocks = [ca.jacobian(e, v) for e in (dae.ode, dae.alg, dae.y) for v in (dae.x, dae.z, dae.u)]
    fun = ca.Function("linear_jacobians", [dae.x, dae.z, dae.u, dae.p], blocks)
    out = fun(point.x, point.z, point.u, point.p)
    mats = [np.array(ca.DM(m).full(), dtype=float) for m in out]
    if not all(np.all(np.isfinite(m)) for m in mats):
        raise ComputationError("the model's Jacobian is not finite at the trim point")
    return mats


def jacobian_matrices(dae: DAE, point: Point) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of the DAE at `point` with z eliminated (all states, inputs and outputs)."""
    fx, fz, fu, gx, gz, gu, hx, hz, hu = _jacobians(dae, point)
    if gz.size == 0:
        return fx, fu, hx, hu
    try:
        zx = -np.linalg.solve(gz, gx)
        zu = -np.linalg.solve(gz, gu)
    except np.linalg.LinAlgError:
        raise ComputationError("the algebraic equations are singular at the trim point (g_z)") from None
    if np.linalg.cond(gz) > 1e14:
        raise ComputationError(
            f"the algebraic equations are ill-conditioned at the trim point (cond {np.linalg.cond(gz):.1e})"
        )
    return fx + fz @ zx, fu + fz @ zu, hx + hz @ zx, hu + hz @ zu


def prune(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Indices of states both reachable from the inputs and reaching the outputs (through nonzeros of A).

    Exact zeros, not a threshold: the entries span twenty decades (bulk modulus over volume against area over
    mass), and an entry that vanishes at the trim point is no coupling of the linear model.
    """
    n = A.shape[0]
    graph = A != 0.0  # graph[i, j]: state j drives state i

    def closure(start: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
        seen = start.copy()
        frontier = start.copy()
        while frontier.any():
            nxt = adjacency[:, frontier].any(axis=1) & ~seen
            seen |= nxt
            frontier = nxt
        return seen

    reach = closure((B != 0).any(axis=1) if B.size else np.zeros(n, bool), graph)
    observe = closure((C != 0).any(axis=0) if C.size else np.zeros(n, bool), graph.T)
    return np.flatnonzero(reach & observe)


def state_space(
    dae: DAE,
    point: Point,
    *,
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    minimal: bool = False,
    name: str | None = None,
) -> ct.StateSpace:
    """The linearised DAE at `point` as a named `control.StateSpace`.

    `inputs` are input names (default all); `outputs` are output or state names (default all outputs). With
    `minimal`, states that the inputs cannot reach or that do not reach the outputs are pruned (structurally).
    """
    A, B, C, D = jacobian_matrices(dae, point)
    in_names = list(dae.input_names if inputs is None else inputs)
    out_names = list(dae.output_names if outputs is None else outputs)
    in_idx = [_index(dae.input_names, n, "input") for n in in_names]
    rows_C, rows_D = [], []
    for n in out_names:
        if n in dae.output_names:
            k = dae.output_names.index(n)
            rows_C.append(C[k]), rows_D.append(D[k, in_idx])
        elif n in dae.state_names:
            rows_C.append(np.eye(A.shape[0])[dae.state_names.index(n)]), rows_D.append(np.zeros(len(in_idx)))
        else:
            raise ComputationError(f"no output or state named {n!r}")
    B, C, D = B[:, in_idx], np.array(rows_C).reshape(len(out_names), A.shape[0]), np.array(rows_D)
    states = list(dae.state_names)
    if minimal:
        keep = prune(A, B, C)
        A, B, C = A[np.ix_(keep, keep)], B[keep], C[:, keep]
        states = [states[i] for i in keep]
    D = D.reshape(len(out_names), len(in_idx))
    return ct.ss(A, B, C, D, states=states, inputs=in_names, outputs=out_names, name=name)


def _index(names: Sequence[str], name: str, kind: str) -> int:
    if name not in names:
        raise ComputationError(f"no {kind} named {name!r} (have {list(names)})")
    return list(names).index(name)


def linearize(
    model: Any,
    trim_point: Any,
    *,
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    hold: Mapping[str, float | None] | Iterable[str] = (),
    drive: Mapping[str, str] | None = None,
    minimal: bool = False,
    name: str | None = None,
) -> ct.StateSpace:
    """The model linearised at a `TrimPoint` as a named `control.StateSpace`.

    States the trim froze (seal wear, accumulators) are held at their values: the analysis is quasi-static in
    them. `hold`, `drive`, `inputs`, `outputs` and `minimal` are as in `reduce` and `state_space`.
    """
    held = {name_: None for name_ in trim_point.frozen}
    held.update(dict(hold) if isinstance(hold, Mapping) else {n: None for n in hold})
    reduced, point = reduce(DAE.of(model), trim_point.point, hold=held, drive=drive)
    return state_space(reduced, point, inputs=inputs, outputs=outputs, minimal=minimal, name=name)
