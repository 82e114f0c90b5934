"""EHSA controller and sensors (seed section 2): PI position law with dead-band and anti-wind-up, current
saturation, dual electrical lanes (each lane drives one torque-motor coil with the same law); the rod LVDT with
its two secondary voltages, the spool and mode-valve LVDTs and the differential-pressure sensor.

LVDTs (ratiometric, one function for the three of a unit): V1 = Vsum/2 (1 + x/x_fs)(1 - short),
V2 = Vsum/2 (1 - x/x_fs); the electronics read x = x_fs (V1 - V2)/(V1 + V2). A short in secondary 1 lowers V1,
breaks the V1 + V2 = const monitor and biases the reading (seed Table 1, f_LVDT = f(V1, V2)). The rod LVDT
(full scale `lvdt_full_scale`) is the one the position loop closes on; the spool LVDT (full scale
`spool_stroke`, zero at the spool null) and the mode-valve LVDT (zero at mid-stroke, full scale
`mode_valve_stroke`, so both spool positions sit inside its linear range) are monitors. All three share the
excitation (`lvdt_sum_voltage`) and the unit's one winding-short severity `fault_lvdt_short` (the parameter
table has one LVDT-short fault per unit).
"""

from __future__ import annotations

from workbench.model.smooth import dead_zone, soft_clip, ssat


def lvdt(x, full_scale, P):
    """(V1, V2, demodulated position) of an LVDT reading x (m from its electrical zero) over +-full_scale."""
    half = 0.5 * P["lvdt_sum_voltage"]
    r = x / full_scale
    v1 = half * (1.0 + r) * (1.0 - P["fault_lvdt_short"])
    v2 = half * (1.0 - r)
    return v1, v2, full_scale * (v1 - v2) / (v1 + v2)


def rod_lvdt(x_rel, P):
    """(V1, V2, demodulated position) of the rod LVDT (x_rel: rod relative to the cylinder)."""
    return lvdt(x_rel, P["lvdt_full_scale"], P)


def spool_lvdt(x_spool, P):
    """(V1, V2, demodulated position) of the servo-valve spool LVDT."""
    return lvdt(x_spool, P["spool_stroke"], P)


def mode_valve_lvdt(x_mode, P):
    """(V1, V2, demodulated position from mid-stroke) of the mode-valve spool LVDT."""
    return lvdt(x_mode - 0.5 * P["mode_valve_stroke"], P["mode_valve_stroke"], P)


def pi_controller(command, measured, integral, active, P):
    """Returns (current demand per lane [A], d(integral)/dt, position error [m]).

    u = Kp e + I with the dead-band on the integral path only (e_db = 0 for |e| < dead-band): inside the band
    the proportional path holds the rod and the integrator stops, so the loop does not hunt around the
    command; outside it the integrator removes the load/leakage/null-bias error. u is clipped (smoothly) at the
    rated current. dI/dt = Ki w(e) e_db - K_aw (I - clip(I)) has two anti-wind-up mechanisms: conditional
    integration (the weight w = 1/(1 + (e/e_w)^2) stops the integrator during large slews, so a step does not
    overshoot by the charge it collected) and a clamp of the integral at the current limit. (Back-calculation
    from the saturated output would wind the integral the other way while the proportional path saturates
    during a slew, and the rod would stop short of the command.) While the unit is not commanded (active = 0)
    the demand is 0 and the integrator bleeds to 0 with the reset time, so a role exchange starts clean."""
    db = P["controller_deadband"]
    e = command - measured
    e_db = dead_zone(e, db, 0.1 * db + 1e-7)
    limit = P["current_limit"]
    u_sat = soft_clip(P["controller_kp"] * e + integral, limit, 0.02 * limit)
    window = 1.0 / (1.0 + (e / P["controller_integration_window"]) ** 2)
    clamp = integral - soft_clip(integral, limit, 0.02 * limit)  # > 0 only beyond the current limit
    d_int = active * (P["controller_ki"] * window * e_db - P["controller_antiwindup_gain"] * clamp) \
        - (1.0 - active) * integral / P["controller_reset_time"]
    return active * u_sat, d_int, e


def lane_voltages(current_demand, lane_1_health, lane_2_health, P):
    """(V1, V2): the two lanes' driver voltages, each the same law (`coil_voltage`) times its lane's health
    (1 = healthy, 0 = failed: no voltage, the coil current decays to zero and the command is ignored). A healthy
    lane multiplies by exactly 1.0, so healthy signals are bit for bit those of the single-voltage circuit."""
    v = coil_voltage(current_demand, P)
    return lane_1_health * v, lane_2_health * v


def coil_voltage(current_demand, P):
    """Lane driver: the voltage that gives the demanded current in a healthy coil at steady state, saturated
    at the amplifier limit (the coil dynamics of Eq. 1 follow from it)."""
    return ssat(P["coil_resistance"] * current_demand, P["amplifier_voltage_limit"])
