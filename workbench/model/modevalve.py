"""Mode valve and stand-by (by-pass) damping of one EHSA (seed section 2 and 3.1).

Energised solenoid: the mode-valve spool moves to full stroke and connects the actuator ports to the
servo-valve control ports. De-energised: the servo-valve ports are blocked, chamber 2 is connected to the return
line through the by-pass passage and chamber 1 to chamber 2 through the calibrated damping orifice, so the surface
motion pushes oil through the orifice and the actuator resists with a force growing with the square of its
velocity (turbulent efflux law, seed section 3.1). The spool is a first-order lag of the solenoid command (pilot
stage and spool); the passages open smoothly between 30 % and 70 % of its stroke.
"""

from __future__ import annotations

import casadi as ca

from workbench.model.smooth import signed_sqrt, smooth_step

DP_EPS = 1.0e3  # Pa: linear core of the square-root efflux law (0.01 bar)


def mode_valve_rate(x_mode, solenoid, P):
    return (solenoid * P["mode_valve_stroke"] - x_mode) / P["mode_valve_time_constant"]


def active_fraction(x_mode, P):
    """0 in by-pass, 1 when the servo-valve is connected."""
    return smooth_step(x_mode / P["mode_valve_stroke"], 0.5, 0.1)


def efflux(cd, area, dp, rho):
    """Turbulent efflux Q = Cd A sqrt(2|dp|/rho) sign(dp) [m^3/s] (positive along dp)."""
    return cd * area * ca.sqrt(2.0 / rho) * signed_sqrt(dp, DP_EPS)


def bypass_flows(active, p1, p2, pr, rho, P):
    """(damping-orifice flow 1 -> 2, by-pass passage flow 2 -> return), both 0 when active."""
    closed = 1.0 - active
    area_d = P["damping_orifice_area"] * (1.0 - P["fault_bypass_blockage"]) * closed
    q_damp = efflux(P["damping_orifice_cd"], area_d, p1 - p2, rho)
    q_port = efflux(P["damping_orifice_cd"], P["mode_valve_port_area"] * closed, p2 - pr, rho)
    return q_damp, q_port
