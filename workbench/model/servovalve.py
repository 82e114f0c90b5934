"""Two-stage jet-pipe servo-valve (seed section 3.1, Eqs. 1-3; Urata's physics-based formulation).

Sign conventions (one consistent set; the seed prints Eq. 2 with the opposite sign of the feedback term, which
corresponds to measuring the nozzle displacement the other way):
- the coils are wound so that a positive current gives a positive spool displacement (extension flow P -> 1);
- theta is the jet-pipe rotation, y_n = l_jp*theta + y_dist the nozzle displacement along the spool axis;
- the feedback spring joins nozzle and spool: force k_fb*(x_s - y_n) on the nozzle (torque l_jp*k_fb*(x_s - y_n))
  and the reaction -k_fb*(x_s - y_n) on the spool (Eq. 3);
- the receivers are crossed, so a nozzle displacement y_n < 0 drives the spool to x_s > 0; with positive current
  the torque is negative, the nozzle moves to y_n < 0, the spool moves to x_s > 0 until the spring force on the
  nozzle balances the torque: x_s ~ -Tm/(l_jp*k_fb) at steady state.
"""

from __future__ import annotations

import math

import casadi as ca

from workbench.model.smooth import ramp, sabs, sabs0, smax, softplus, ssat, ssign
from workbench.model.supply import check_valve_drop

MU0 = 4.0e-7 * math.pi  # H/m, vacuum permeability


# --- first stage -----------------------------------------------------------------------------------------------

def coil_derivatives(V1, V2, i1, i2, P):
    """Eq. 1: coil k on its lane's driver voltage Vk (healthy lanes: the same voltage on both, the two coils in
    parallel); coil 1 shorted by Ws (R1 = Rs(1 - Ws))."""
    Ws = P["fault_winding_short"]
    Rs, Ls = P["coil_resistance"], P["coil_inductance"]
    return (V1 - Rs * (1.0 - Ws) * i1) / Ls, (V2 - Rs * i2) / Ls


def torque_motor_torque(i1, i2, theta, P):
    """Tm(i1, i2, PhiP): torque of the four-gap permanent-magnet torque motor (Merritt 1967 eq. 5-82 derived
    from the magnetic circuit, Urata's model). With the gaps g -+ a*theta, the fluxes in the closing and opening
    gaps are (PhiP*g +- mu0*Ag*Nc/2)/(g -+ a*theta), and T = a/(mu0*Ag)*(Phi_closing^2 - Phi_opening^2). It gives
    Kt = 2(a/g)N*PhiP per ampere-turn and the magnetic negative spring Km = 4(a/g)^2 (g/(mu0 Ag)) PhiP^2.
    Coil 1 loses the shorted turns (N1 = N(1 - Ws)); a degraded magnet is PhiP*(1 - fault_magnet)."""
    a, g, Ag = P["torque_motor_arm"], P["torque_motor_air_gap"], P["torque_motor_gap_area"]
    phi = P["magnet_flux"] * (1.0 - P["fault_magnet"])
    # the minus sign is the winding polarity: positive current -> negative torque -> positive spool (see above)
    Nc = -P["coil_turns"] * ((1.0 - P["fault_winding_short"]) * i1 + i2)
    x = a * theta
    g_close = smax(g - x, 0.05 * g, 0.01 * g)  # keeps the gaps open in wild transients (armature on a pole)
    g_open = smax(g + x, 0.05 * g, 0.01 * g)
    m = 0.5 * MU0 * Ag * Nc
    return a / (MU0 * Ag) * ((phi * g + m) ** 2 / g_close**2 - (phi * g - m) ** 2 / g_open**2)


def nozzle_displacement(theta, P):
    return P["jet_pipe_length"] * theta + P["fault_jet_pipe_distortion"]


def feedback_spring_force(x_spool, y_n, P):
    """Force of the feedback spring on the nozzle, k_fb*(1 - fault)*(x_s - y_n) (Eqs. 2-3)."""
    return P["feedback_spring_stiffness"] * (1.0 - P["fault_feedback_spring"]) * (x_spool - y_n)


def jet_pipe_acceleration(Tm, theta, omega, F_fb, P):
    """Eq. 2: I_jp theta'' = Tm - k_jp theta - c_jp theta' + l_jp F_fb."""
    return (Tm - P["jet_pipe_anchor_stiffness"] * theta - P["jet_pipe_damping"] * omega
            + P["jet_pipe_length"] * F_fb) / P["jet_pipe_inertia"]


def jet_flow(ps, pr, rho, P):
    """Jet flow Q_jet = Cd pi r^2 (1 - blockage) sqrt(2 (ps - pr)/rho) [m^3/s] and the (smoothly floored)
    jet pressure ps - pr."""
    dps = smax(ps - pr, 1.0e5, 1.0e5)
    area = math.pi * P["jet_radius"] ** 2 * (1.0 - P["fault_jet_pipe_blockage"])
    return P["jet_discharge_coefficient"] * area * ca.sqrt(2.0 * dps / rho), dps


def receiver_overlap_difference(y_n, r_jet):
    """Normalised difference of the jet area covering the two receivers, for a round jet of radius r over two
    half-planes split by a thin web: (2/pi)(asin u + u sqrt(1 - u^2)), u = y_n/r, saturating at +-1.

    Written in the half-angle psi = asin(u) as (2/pi)(psi + sin(2 psi)/2), whose derivative (4/pi)cos^2(psi)
    stays finite at full deflection (the form in u has an inf - inf derivative at |u| = 1); psi is a smooth
    saturation of u at +-pi/2 with the exact small-signal slope (error < 5 % of the overlap for |u| < 0.7)."""
    psi = 0.5 * math.pi * ssat(y_n / r_jet * (2.0 / math.pi), 1.0, 4)
    return (2.0 / math.pi) * (psi + 0.5 * ca.sin(2.0 * psi))


def control_pressure_difference(y_n, v_spool, ps, pr, rho, P):
    """pv1 - pv2 acting on the spool: blocked-receiver recovery eta*(ps - pr)*(1 - blockage) times the overlap
    difference (receivers crossed: y_n < 0 gives pv1 > pv2), minus the drop across the receivers' source
    resistance R = eta*(ps - pr)/(fraction*Q_jet) caused by the spool-end flows A_s*x_s' (quasi-static receiver
    and spool-end volumes: their compressibility time constants are microseconds)."""
    q_jet, dps = jet_flow(ps, pr, rho, P)
    healthy = 1.0 - P["fault_jet_pipe_blockage"]
    dp_blocked = P["jet_pressure_recovery"] * dps * healthy
    resistance = dp_blocked / (P["receiver_flow_fraction"] * q_jet)
    dp_rec = -dp_blocked * receiver_overlap_difference(y_n, P["jet_radius"])
    return dp_rec - 2.0 * resistance * P["spool_end_area"] * v_spool


# --- second stage ----------------------------------------------------------------------------------------------

def orifice(area, hydraulic_diameter, dp, rho, nu, cd_inf, flow_number_crit, dp_eps=100.0):
    """Sharp-edged orifice valid from laminar to turbulent flow (Borutzky et al. 2002):
    Cd = Cd_inf * tanh(2*lambda/lambda_crit), lambda = D_h sqrt(2|dp|/rho)/nu the flow number (the Reynolds
    number of the ideal jet), Q = Cd A sqrt(2|dp|/rho) sign(dp). Q is linear in dp near 0 (laminar limit) and
    smooth everywhere. Returns (Q, Cd, |dp|-like magnitude used for flow forces)."""
    s = sabs(dp, dp_eps)
    lam = hydraulic_diameter * ca.sqrt(2.0 * s / rho) / nu
    cd = cd_inf * ca.tanh(2.0 * lam / flow_number_crit)
    return cd * area * ca.sqrt(2.0 / rho) * dp / ca.sqrt(s), cd


def land(opening, dp, rho, nu, P):
    """One metering land: area w*sqrt(o+^2 + rc^2) (the radial clearance rc keeps a leakage area at and beyond
    closure, Merritt 1967 section 5.3), hydraulic diameter 2*sqrt(o+^2 + rc^2) of the slot. Returns the flow and
    the steady flow force magnitude 2 Cd A |dp| cos(theta) (= rho Q v cos(theta)), which always acts to close
    the land."""
    rc = P["spool_radial_clearance"]
    h = ca.sqrt(ramp(opening, 1.0e-7) ** 2 + rc * rc)
    area = P["spool_port_width"] * h
    q, cd = orifice(area, 2.0 * h, dp, rho, nu, P["valve_discharge_coefficient"],
                    P["valve_critical_flow_number"])
    force = 2.0 * cd * area * sabs0(dp, 1.0e3) * ca.cos(P["flow_force_jet_angle"])
    return q, force


def metering_flows(x_spool, ps, pr, p1, p2, rho, nu, P, check_valve: bool = False):
    """Four-land critical-centre spool: flows Q1, Q2 into the control ports 1 and 2 and the steady flow force
    F_f (positive = towards closing for x_s > 0, i.e. opposing +x_s). Lands P->1 and 2->R open with +x_s,
    lands 1->R and P->2 with -x_s; underlap u adds to every opening. `check_valve`: the supply lands sit behind
    the inlet check valve (supply.py), so no flow goes from a chamber back into the supply line."""
    u = P["spool_underlap"]
    inlet = check_valve_drop if check_valve else (lambda dp: dp)
    q_p1, f_p1 = land(u + x_spool, inlet(ps - p1), rho, nu, P)
    q_1r, f_1r = land(u - x_spool, p1 - pr, rho, nu, P)
    q_p2, f_p2 = land(u - x_spool, inlet(ps - p2), rho, nu, P)
    q_2r, f_2r = land(u + x_spool, p2 - pr, rho, nu, P)
    flow_force = f_p1 + f_2r - f_1r - f_p2
    return q_p1 - q_1r, q_p2 - q_2r, flow_force


def spool_force(dp_control, F_fb_nozzle, x_spool, v_spool, flow_force, P):
    """Right-hand side of Eq. 3 without inertia: (pv1 - pv2) A_s - k_fb (x_s - y_n) - c x_s' - F_f - F_fr,s
    (the spring force on the spool is the reaction of F_fb on the nozzle)."""
    friction = P["spool_coulomb_friction"] * ssign(v_spool, 1.0e-4)
    return (dp_control * P["spool_end_area"] - F_fb_nozzle - P["spool_viscous_damping"] * v_spool
            - flow_force - friction + spool_stop_force(x_spool, P))


def spool_stop_force(x_spool, P):
    """Smooth sleeve end stops at +-spool_stroke (1e6 N/m, corners rounded over 2 um)."""
    s = P["spool_stroke"]
    return -1.0e6 * (softplus(x_spool - s, 2e-6) - softplus(-x_spool - s, 2e-6))
