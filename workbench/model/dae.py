"""`SymbolicDAE`: the symbolic pieces of a semi-explicit DAE, shared by the model and its reduced copies.

    dx/dt = ode(x, z, u, p),   0 = alg(x, z, u, p),   y = y(x, z, u, p)

The full `EHSAModel` carries more (functions, scales, units); the linear analysis and the staged identification
cut reduced DAEs out of it and carry exactly these fields.
"""

from __future__ import annotations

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
