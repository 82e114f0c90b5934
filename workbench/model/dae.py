"""`SymbolicDAE`: the symbolic pieces of a semi-explicit DAE, shared by the model and its reduced copies.

    dx/dt = ode(x, z, u, p),   0 = alg(x, z, u, p),   y = y(x, z, u, p)

The full `EHSAModel` carries more (functions, scales, units); the linear analysis and the staged identification
cut reduced DAEs out of it with the toolbox below (`replace_states`, `output_closure`) and carry exactly these
fields.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True, eq=False)
class SymbolicDAE:
    """Identity semantics: comparing CasADi expressions element-wise would be symbolic, not boolean."""

    x: ca.SX
    z: ca.SX
    u: ca.SX
    p: ca.SX
    ode: ca.SX
    alg: ca.SX
    y: ca.SX
    state_names: tuple[str, ...]
    alg_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]

    @property
    def nx(self) -> int:
        return self.x.shape[0]

    @property
    def nz(self) -> int:
        return self.z.shape[0]

    def used_parameters(self) -> list[int]:
        """Indices of the parameters that the equations or outputs depend on."""
        expr = ca.vertcat(self.ode, self.alg, self.y)
        return [i for i in range(self.p.shape[0]) if ca.depends_on(expr, self.p[i])]


# --- the DAE toolbox: cutting reduced DAEs out of a model ------------------------------------------------------
#
# Both the linear analysis (a blocked rod, the spool as an input) and the staged identification (states replaced
# by measured channels) cut sub-models out of the full DAE. They share these two steps: replacing states by
# constants or new inputs, and keeping only what chosen outputs depend on.


def split(v: ca.SX) -> list[ca.SX]:
    """The elements of a column vector."""
    return [v[i] for i in range(v.shape[0])]


@dataclass(frozen=True, eq=False)
class StateReplacement:
    """A DAE's equations with some states replaced (`replace_states`)."""

    ode: list[ca.SX]  # every state's equation (replaced states' included, for the caller to drop)
    alg: list[ca.SX]
    y: list[ca.SX]
    inputs: dict[str, ca.SX]  # new input symbols by name, in the order they were created
    removed: tuple[int, ...]  # indices of the replaced states


def replace_states(
    dae: SymbolicDAE,
    *,
    hold: Mapping[str, float] | None = None,
    drive: Mapping[str, tuple[str, float | None]] | None = None,
    outputs: Sequence[int] | None = None,
) -> StateReplacement:
    """Replace states of `dae`: `hold` {state: value} by constants, `drive` {state: (input, gain)} by a new input
    divided by `gain` (state = input / gain; None: the input itself; states driven by one input name share its
    symbol). `outputs`
    selects output rows (default all). Unknown state names are a `ComputationError`."""
    from bench_data.errors import ComputationError

    hold, drive = dict(hold or {}), dict(drive or {})
    unknown = [n for n in [*hold, *drive] if n not in dae.state_names]
    if unknown:
        raise ComputationError(f"no such state(s) in the model: {unknown}")
    xs = split(dae.x)
    inputs: dict[str, ca.SX] = {}
    for channel, _ in drive.values():  # new inputs in the order `drive` names them
        inputs.setdefault(channel, ca.SX.sym(channel))
    old, new, removed = [], [], []
    for i, name in enumerate(dae.state_names):
        if name in hold:
            old.append(xs[i])
            new.append(ca.SX(float(hold[name])))
        elif name in drive:
            channel, gain = drive[name]
            symbol = inputs[channel]
            old.append(xs[i])
            new.append(symbol if gain is None else symbol / gain)
        else:
            continue
        removed.append(i)
    ys = split(dae.y)
    y = [ys[k] for k in outputs] if outputs is not None else ys
    ode, alg = split(dae.ode), split(dae.alg)
    if old:
        ode, alg, y = (ca.substitute(e, old, new) if e else e for e in (ode, alg, y))
    return StateReplacement(list(ode), list(alg), list(y), inputs, tuple(removed))


def output_closure(dae: SymbolicDAE, rep: StateReplacement) -> tuple[list[int], bool]:
    """(indices of the remaining states, whether the algebraic variables are needed) that the selected outputs
    depend on, directly or through the remaining equations."""
    xs, zs = split(dae.x), split(dae.z)
    free = [i for i in range(len(xs)) if i not in rep.removed]
    need_x: set[int] = set()
    need_z = False
    frontier = list(rep.y)
    while frontier:
        expr = ca.vertcat(*frontier)
        frontier = []
        for i in free:
            if i not in need_x and ca.depends_on(expr, xs[i]):
                need_x.add(i)
                frontier.append(rep.ode[i])
        if not need_z and zs and ca.depends_on(expr, ca.vertcat(*zs)):
            need_z = True
            frontier.extend(rep.alg)
    return sorted(need_x), need_z
