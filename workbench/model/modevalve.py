"""Mode valve and stand-by (by-pass) damping of one EHSA (seed section 2 and 3.1).

Energised solenoid: the mode-valve spool moves to full stroke and connects the actuator ports to the
servo-valve control ports. De-energised: the servo-valve ports are blocked and each chamber is connected to the
return line through the calibrated damping orifice, in parallel with an anti-cavitation check valve. The oil
leaving the contracting chamber is forced through its orifice into the return gallery and refills the expanding
chamber through its check valve, so the actuator resists the surface motion with a force growing with the square
of its velocity (turbulent efflux law, seed section 3.1) in both directions, without drawing a chamber into
vacuum and with the rod-area difference of the asymmetric cylinder exchanged with the return line. The spool is
a first-order lag of the solenoid command (pilot stage and spool); the passages switch smoothly between 40 % and
60 % of its stroke.
"""

from __future__ import annotations

import casadi as ca

from workbench.model.smooth import ramp, signed_sqrt, smooth_step

DP_EPS = 1.0e3  # Pa: linear core of the square-root efflux law (0.01 bar)


def mode_valve_rate(x_mode, solenoid, P):
    return (solenoid * P["mode_valve_stroke"] - x_mode) / P["mode_valve_time_constant"]


def active_fraction(x_mode, P):
    """0 in by-pass, 1 when the servo-valve is connected (residual 2e-9 at the ends of the stroke)."""
    return smooth_step(x_mode / P["mode_valve_stroke"], 0.5, 0.05)


def efflux(cd, area, dp, rho):
    """Turbulent efflux Q = Cd A sqrt(2|dp|/rho) sign(dp) [m^3/s] (positive along dp)."""
    return cd * area * ca.sqrt(2.0 / rho) * signed_sqrt(dp, DP_EPS)


def check_valve(cd, area, dp, rho):
    """Anti-cavitation check valve, flow along dp only: Cd A sqrt(2 dp+/rho) written as
    Cd A sqrt(2/rho) dp+ / sqrt(dp+ + eps) with dp+ a smooth max(dp, 0) over eps = 10 Pa, so the closed valve
    passes nothing (asymptotically) and the open one follows the square-root law above ~1 kPa."""
    eps = 10.0
    dp_open = ramp(dp, eps)
    return cd * area * ca.sqrt(2.0 / rho) * dp_open / ca.sqrt(dp_open + eps)


def bypass_flows(active, p1, p2, pr, rho, P):
    """Net flows (chamber 1 -> return, chamber 2 -> return) through the damping orifices (area reduced by
    fault_bypass_blockage) and against the check valves; both 0 when the unit is active."""
    closed = 1.0 - active
    area_d = P["damping_orifice_area"] * (1.0 - P["fault_bypass_blockage"]) * closed
    area_cv = P["anti_cavitation_valve_area"] * closed
    cd = P["damping_orifice_cd"]
    return tuple(efflux(cd, area_d, p - pr, rho) - check_valve(cd, area_cv, pr - p, rho) for p in (p1, p2))


def restrictor_area_for_flow(q: float, dp: float, params, temperature: float = 313.15) -> float:
    """Bench restrictor area [m^2] that passes q [m^3/s] at the pressure drop dp [Pa] (turbulent efflux with
    `restrictor_cd`, oil density at `temperature`), e.g. the seed's 3.03 L/min at 270 bar."""
    from workbench.model import fluid

    rho = float(fluid.density(temperature, params))
    return float(q) / (params["restrictor_cd"] * (2.0 * float(dp) / rho) ** 0.5)
