"""Valve coefficients and the hydraulic mode at a trim point.

Merritt's linearised valve ("Hydraulic Control Systems", 1967, sec. 5.2): with the load flow
QL = (Q1 - Q2)/2 (Q1 into chamber 1, Q2 into chamber 2) and the load pressure pL = p1 - p2,

    dQL = Kq dxs - Kc dpL,   Kq = dQL/dxs (flow gain),   Kc = -dQL/dpL (flow-pressure coefficient),
    Kp = Kq / Kc (pressure sensitivity).

They are taken from the model's own metering-flow outputs by differentiating them with respect to the spool
position and the chamber pressures (the algebraic variables eliminated, other states held), with the pressure
perturbation split as dp1 = +dpL/2, dp2 = -dpL/2. For an under-lapped critically symmetric valve at null they
are Kq0 = 2 Cd w sqrt(Ps/rho), Kc0 = Cd w U / sqrt(rho Ps), Kp0 = 2 Ps / U (Merritt eqs. 5-53..5-55).

The hydraulic mode is the moving mass on the oil springs of both chambers (Merritt sec. 6.2). Its natural
frequency omega_h and damping ratio zeta_h are read from one and the same pole pair: the lowest oscillatory
(lightly damped) pole pair of the spool -> rod-velocity transfer function (python-control's `damp`). Merritt's
rigid-link formula sqrt(K_h / m), with the stiffness K_h from the Jacobian, is kept beside it as
`omega_h_rigid` (equal to omega_h when links and mounts are rigid; above it when they are compliant).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np

from bench_data.errors import ComputationError
from workbench.linear import roles, transfer
from workbench.linear.linearize import DAE, jacobian_matrices, reduce


@dataclass(frozen=True)
class ValveCoefficients:
    Kq: float  # m^2/s, flow gain dQL/dxs
    Kc: float  # m^3/(s Pa), flow-pressure coefficient -dQL/dpL
    Kp: float  # Pa/m, pressure sensitivity Kq/Kc
    spool_position: float  # m, at trim
    load_pressure: float  # Pa, p1 - p2 at trim


@dataclass(frozen=True)
class HydraulicMode:
    omega_h: float  # rad/s, natural frequency of the lowest oscillatory pole pair of spool -> rod velocity
    zeta_h: float  # damping ratio of that same pole pair
    stiffness: float  # N/m, hydraulic stiffness K_h of the trapped oil
    mass: float  # kg, moving mass with rigid links
    omega_mode: float  # rad/s, the same as omega_h (kept for the callers that read it by this name)
    omega_h_rigid: float  # rad/s, Merritt's rigid-link formula sqrt(K_h / m)


def _linear_full(model: Any, tp: Any) -> tuple[DAE, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    reduced, point = reduce(DAE.of(model), tp.point, hold={n: None for n in tp.frozen})
    return (reduced, *jacobian_matrices(reduced, point))


def valve_coefficients(model: Any, tp: Any) -> ValveCoefficients:
    """Kq, Kc, Kp of the main stage at the trim point `tp`."""
    dae, _, _, C, _ = _linear_full(model, tp)
    iq1, iq2 = roles.output(model, "metering_flow_1"), roles.output(model, "metering_flow_2")
    ixs, ip1, ip2 = (dae.state_names.index(model.state_names[roles.state(model, r)])
                     for r in ("spool_position", "p1", "p2"))
    # Q2 into chamber 2 falls as p2 rises; a model that counts it outwards gets its sign flipped here.
    sign2 = 1.0 if C[iq2, ip2] <= 0.0 else -1.0
    q_load = 0.5 * (C[iq1] - sign2 * C[iq2])  # dQL/dx for every state x
    Kq = float(q_load[ixs])
    Kc = float(-0.5 * (q_load[ip1] - q_load[ip2]))
    if not Kc > 0.0:
        raise ComputationError(f"flow-pressure coefficient Kc = {Kc:.3e} is not positive at the trim point")
    xs = tp.x[roles.state(model, "spool_position")]
    dp = tp.x[roles.state(model, "p1")] - tp.x[roles.state(model, "p2")]
    return ValveCoefficients(Kq, Kc, Kq / Kc, float(xs), float(dp))


def moving_mass(model: Any, p: np.ndarray) -> float:
    """Mass (kg) the piston drives with rigid links: rod plus load body (bench mass, or the surface inertia
    referred to the horn for an aero load)."""
    values = dict(zip(model.param_names, p, strict=True))
    names = roles.param_names(model, "moving_mass")
    config = getattr(model, "config", None)
    if getattr(config, "load", "bench") == "aero":
        names = [n for n in names if n != "bench_mass"]
        extra = values["surface_inertia"] / values["horn_radius"] ** 2
    else:
        extra = 0.0
    return float(sum(values[n] for n in names) + extra)


def hydraulic_mode(model: Any, tp: Any) -> HydraulicMode:
    """omega_h, zeta_h (one pole pair), K_h, the moving mass and the rigid-link frequency at `tp`.

    K_h = -sum_i (dF_piston/dp_i)(dp_i'/dv_rod): the force the trapped oil returns per unit rod displacement
    (= beta (A1^2/V1 + A2^2/V2)); omega_h_rigid = sqrt(K_h / m) with the rigid-link moving mass (Merritt's
    formula). omega_h and zeta_h are the natural frequency and damping ratio of the same pole pair, the lowest
    oscillatory pair of spool -> rod velocity: the load moving on the oil in series with the link and
    attachment springs (equal to omega_h_rigid when those are rigid; without an oscillatory pair, the pole
    nearest omega_h_rigid).
    """
    dae, A, _, C, _ = _linear_full(model, tp)
    iv = dae.state_names.index(model.state_names[roles.state(model, "rod_velocity")])
    ips = [dae.state_names.index(model.state_names[roles.state(model, r)]) for r in ("p1", "p2")]
    k_force = roles.output(model, "piston_force")
    stiffness = -sum(C[k_force, k] * A[k, iv] for k in ips)
    if not stiffness > 0.0:
        raise ComputationError("no hydraulic spring at the trim point (K_h <= 0)")
    mass = moving_mass(model, tp.p)
    omega_rigid = float(np.sqrt(stiffness / mass))
    with np.errstate(invalid="ignore", divide="ignore"):  # a pole at the origin has no damping ratio
        wn, zeta, poles = ct.damp(transfer.spool_to_rod_velocity(model, tp), doprint=False)
    oscillatory = np.flatnonzero(np.asarray(poles).imag > 0)
    if oscillatory.size:  # the lowest oscillatory mode: the load on the oil, link and attachment springs
        k = oscillatory[np.argmin(wn[oscillatory])]
    else:  # overdamped: the pole nearest omega_h
        k = int(np.argmin(np.abs(np.log(np.maximum(wn, 1e-300) / omega_rigid))))
    return HydraulicMode(float(wn[k]), float(zeta[k]), float(stiffness), mass, float(wn[k]), omega_rigid)
