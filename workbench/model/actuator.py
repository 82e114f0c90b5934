"""Asymmetric actuator (seed Eq. 4): chamber continuity with an effective bulk modulus, rod and cylinder
dynamics with the airframe attachment spring-damper, pressure-dependent Stribeck seal friction and smooth end
stops.

Deviation from the printed Eq. 4, for Newton's third law: friction and viscous forces act on the relative
velocity v_rel = x' - y' of rod and cylinder, with opposite signs on the two bodies (the seed prints -F_fr on
both and gamma*x', gamma*y'). The rod also carries the link force to the load body (bench mass or surface).
"""

from __future__ import annotations

import casadi as ca

from workbench.model import fluid
from workbench.model.smooth import ramp, softplus


def chamber_volumes(x_rel, P):
    """V1 = V_dead,1 + A1 (s + x_rel), V2 = V_dead,2 + A2 (s - x_rel); x_rel = x - y from mid-stroke
    (so V0,i of Eq. 4, the mid-stroke volumes, are V_dead,i + A_i s)."""
    s = P["stroke_half"]
    return (P["dead_volume_1"] + P["piston_area_extend"] * (s + x_rel),
            P["dead_volume_2"] + P["piston_area_retract"] * (s - x_rel))


def pressure_derivatives(p1, p2, T, V1, V2, q1_net, q2_net, P):
    """Eq. 4, continuity: dp_i/dt = beta(p_i, T) / V_i * (net flow into chamber i, boundary work included)."""
    return (fluid.bulk_modulus(p1, T, P) / V1 * q1_net, fluid.bulk_modulus(p2, T, P) / V2 * q2_net)


def seal_friction(v_rel, p1, p2, P):
    """Smooth Stribeck seal friction (seed ref. [18], Stribeck form), force opposing v_rel [N]:
    [Fc + (Fs - Fc) exp(-(v/vs)^2)] tanh(v/v_eps), Fc = Fc0 + k_p (p1 + p2) for pressure-energised seals,
    Fs = ratio * Fc. The viscous part gamma*v is separate (Eq. 4)."""
    fc = P["seal_coulomb_friction"] + P["seal_friction_pressure_coeff"] * (ramp(p1, 1e4) + ramp(p2, 1e4))
    fs = P["seal_stribeck_ratio"] * fc
    stribeck = fc + (fs - fc) * ca.exp(-((v_rel / P["seal_stribeck_velocity"]) ** 2))
    return stribeck * ca.tanh(v_rel / P["friction_smoothing_velocity"])


def end_stop_force(x_rel, P):
    """Smooth end stops at +-stroke_half, force on the rod (restoring), contact softened over 50 um
    (softplus: no force away from the stops)."""
    s, k = P["stroke_half"], P["end_stop_stiffness"]
    return -k * (softplus(x_rel - s, 5e-5) - softplus(-x_rel - s, 5e-5))


def mechanics(p1, p2, x, v, y, vy, F_link, P, z=0.0, vz=0.0):
    """Eq. 4 momentum balances. Returns (rod acceleration, cylinder acceleration, friction force, piston force).
    `z`, `vz`: the airframe attachment's displacement and velocity (Eq. 4's k_s (z - y) + c_s (z' - y'))."""
    x_rel, v_rel = x - y, v - vy
    f_piston = p1 * P["piston_area_extend"] - p2 * P["piston_area_retract"]
    f_fr = seal_friction(v_rel, p1, p2, P)
    f_int = f_piston - f_fr - P["actuator_viscous_friction"] * v_rel + end_stop_force(x_rel, P)
    a_rod = (f_int + F_link) / P["rod_mass"]
    a_cyl = (-f_int + P["attachment_stiffness"] * (z - y) + P["attachment_damping"] * (vz - vy)) \
        / P["cylinder_mass"]
    return a_rod, a_cyl, f_fr, f_piston
