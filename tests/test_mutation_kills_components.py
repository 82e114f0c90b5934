"""Hand-computed cases for the model's remaining component modules (controller, mode valve, supply check valve),
added to the mutation set with this file (issue 23, item 3: "the model's component modules").

Operating points are chosen where the smoothing of a function is negligible against the tolerance (its width
is stated next to each), so the expected value is the stated law evaluated by hand.
"""

from __future__ import annotations

import math

import pytest

from workbench.model import controller, modevalve, supply
from workbench.model.parameters import ParameterSet

NOMINAL = ParameterSet.nominal().as_dict()
RHO = 845.0  # kg/m^3, 40 degC


def _f(x) -> float:
    return float(x)


@pytest.mark.parametrize("reader, x, zero, full_scale", [
    (controller.rod_lvdt, 0.012, 0.0, 0.05),
    (controller.spool_lvdt, -2e-4, 0.0, 5e-4),
    (controller.mode_valve_lvdt, 2.4e-3, 1.5e-3, 3e-3),  # zero at mid-stroke of the 3 mm mode valve
])
def test_lvdts_with_a_shorted_secondary_by_hand(reader, x, zero, full_scale):
    """V1 = Vsum/2 (1 + r)(1 - short), V2 = Vsum/2 (1 - r), r = (x - zero) / full scale, read back as
    fs (V1 - V2) / (V1 + V2) (Vsum 7 V, short 0.2): the short biases the reading; healthy, it is exact."""
    r = (x - zero) / full_scale
    v1, v2 = 3.5 * (1 + r) * 0.8, 3.5 * (1 - r)
    got = reader(x, {**NOMINAL, "fault_lvdt_short": 0.2})
    assert [_f(g) for g in got] == pytest.approx([v1, v2, full_scale * (v1 - v2) / (v1 + v2)], rel=1e-12)
    healthy = reader(x, NOMINAL)
    assert _f(healthy[2]) == pytest.approx(x - zero, rel=1e-12)
    assert _f(healthy[0]) + _f(healthy[1]) == pytest.approx(7.0, rel=1e-12)


def test_pi_controller_outside_the_dead_band_by_hand():
    """e = 1.5 mm (dead-band 50 um, smoothed over 5.1 um: e_db = e - db to 4e-6 relative), I = 1 mA: u = Kp e + I
    = 4 mA (below the 10 mA limit, the clip's softplus is e^-30 away); window 1 / (1 + (e / 0.5 mm)^2) = 0.1;
    active 0.7: d(I)/dt = 0.7 Ki 0.1 (e - db) - 0.3 I / 50 ms, demand 0.7 u."""
    e, integral, active = 1.5e-3, 1e-3, 0.7
    u, d_int, err = controller.pi_controller(0.05, 0.05 - e, integral, active, NOMINAL)
    assert _f(err) == pytest.approx(e, rel=1e-12)
    assert _f(u) == pytest.approx(active * (2.0 * e + integral), rel=1e-9)
    expected = active * 1.5 * 0.1 * (e - 5e-5) - (1 - active) * integral / 0.05
    assert _f(d_int) == pytest.approx(expected, rel=1e-4)


def test_pi_controller_inside_the_dead_band_and_beyond_the_current_limit():
    """Inside the dead-band (e = 10 um) the integrator stops (e_db < 1e-7 m against e = 1e-5) and only the
    proportional path acts; an integral of 20 mA (twice the limit) is bled at K_aw (I - 10 mA) = 50 * 10 mA and
    the demand is clipped to the 10 mA limit; an inactive unit demands nothing and bleeds I / 50 ms."""
    u, d_int, _ = controller.pi_controller(1e-5, 0.0, 0.0, 1.0, NOMINAL)
    assert _f(u) == pytest.approx(2.0 * 1e-5, rel=1e-9)
    assert abs(_f(d_int)) < 1.5 * 1e-7
    u, d_int, _ = controller.pi_controller(1.5e-3, 0.0, 0.02, 1.0, NOMINAL)
    assert _f(u) == pytest.approx(0.01, rel=1e-9)
    assert _f(d_int) == pytest.approx(1.5 * 0.1 * (1.5e-3 - 5e-5) - 50.0 * 0.01, rel=1e-4)
    u, d_int, _ = controller.pi_controller(1e-3, 0.0, 4e-3, 0.0, NOMINAL)
    assert _f(u) == 0.0
    assert _f(d_int) == pytest.approx(-4e-3 / 0.05, rel=1e-12)


def test_lane_voltages_are_the_saturated_coil_law_times_the_lane_health():
    """V = ssat(R i, 10 V) = R i / (1 + (R i / 10)^8)^(1/8): 7 mA in 200 ohm -> 1.4 V (the saturation takes
    (0.14)^8 / 8 = 1.8e-8 off); 1 A -> the 10 V limit; a failed lane gives 0, a half-failed lane half."""
    v = 1.4 / (1.0 + 0.14**8) ** 0.125
    v1, v2 = controller.lane_voltages(7e-3, 1.0, 0.5, NOMINAL)
    assert (_f(v1), _f(v2)) == pytest.approx((v, 0.5 * v), rel=1e-12)
    assert _f(v1) < 1.4  # and it is there (the law is not linear)
    v1, v2 = controller.lane_voltages(1.0, 1.0, 0.0, NOMINAL)
    assert _f(v1) == pytest.approx(200.0 / (1.0 + 20.0**8) ** 0.125, rel=1e-12) and _f(v2) == 0.0
    assert _f(controller.coil_voltage(-1.0, NOMINAL)) == pytest.approx(-10.0, rel=1e-9)


def test_mode_valve_spool_and_its_switching_fraction():
    """dx/dt = (solenoid stroke - x) / tau (3 mm, 20 ms); the active fraction 0.5 (1 + tanh((x / stroke - 0.5)
    / 0.05)): 0.5 at mid-stroke, 0.5 (1 + tanh 2) at 60 %, ~2e-9 at the de-energised end."""
    assert _f(modevalve.mode_valve_rate(1e-3, 1.0, NOMINAL)) == pytest.approx((3e-3 - 1e-3) / 0.02, rel=1e-12)
    assert _f(modevalve.mode_valve_rate(1e-3, 0.0, NOMINAL)) == pytest.approx(-1e-3 / 0.02, rel=1e-12)
    assert _f(modevalve.active_fraction(1.5e-3, NOMINAL)) == pytest.approx(0.5, rel=1e-12)
    assert _f(modevalve.active_fraction(1.8e-3, NOMINAL)) == pytest.approx(0.5 * (1 + math.tanh(2.0)), rel=1e-12)
    assert 0 < _f(modevalve.active_fraction(0.0, NOMINAL)) < 3e-9


def test_efflux_and_anti_cavitation_check_valve_by_hand():
    """Q = Cd A sqrt(2 |dp| / rho) sign(dp) (linear core 0.01 bar: 2.5e-7 relative at 10 bar); the check valve
    passes the same law forwards (its 10 Pa smoothing: 5e-6 relative at 10 bar) and < 1e-8 of it backwards."""
    cd, area, dp = 0.7, 3.15e-6, 10e5
    law = cd * area * math.sqrt(2 * dp / RHO)
    assert _f(modevalve.efflux(cd, area, dp, RHO)) == pytest.approx(law, rel=1e-6)
    assert _f(modevalve.efflux(cd, area, -dp, RHO)) == pytest.approx(-law, rel=1e-6)
    assert _f(modevalve.check_valve(cd, area, dp, RHO)) == pytest.approx(law, rel=1e-5)
    assert 0 <= _f(modevalve.check_valve(cd, area, -dp, RHO)) < 1e-8 * law


def test_bypass_flows_in_stand_by_and_none_when_active():
    """Stand-by (active 0), damping orifice 3.15 mm^2 blocked by 30 %, check valves 20 mm^2, Cd 0.7: chamber 1
    at 60 bar over a 5 bar return drains through its orifice; chamber 2 at 1 bar refills through its check valve
    (and its orifice, backwards; the check valve's 10 Pa smoothing is 1.25e-5
    relative at 4 bar); an active unit has no by-pass flow at all."""
    params = {**NOMINAL, "fault_bypass_blockage": 0.3}
    pr, p1, p2 = 5e5, 60e5, 1e5
    q1, q2 = modevalve.bypass_flows(0.0, p1, p2, pr, RHO, params)
    a_d, a_cv = 3.15e-6 * 0.7, 2e-5
    assert _f(q1) == pytest.approx(0.7 * a_d * math.sqrt(2 * (p1 - pr) / RHO), rel=1e-5)
    refill = 0.7 * a_cv * math.sqrt(2 * (pr - p2) / RHO) + 0.7 * a_d * math.sqrt(2 * (pr - p2) / RHO)
    assert _f(q2) == pytest.approx(-refill, rel=3e-5)
    assert [_f(q) for q in modevalve.bypass_flows(1.0, p1, p2, pr, RHO, params)] == [0.0, 0.0]


def test_restrictor_area_for_the_seed_detection_flow():
    """A = Q / (Cd sqrt(2 dp / rho)): 3.03 L/min at 270 bar with Cd 0.61 and rho 845 kg/m^3 (40 degC); at 80 degC
    the density is 845 (1 - 7e-4 * 40)."""
    q, dp = 3.03 / 60000.0, 270e5
    assert modevalve.restrictor_area_for_flow(q, dp, NOMINAL) == pytest.approx(
        q / (0.61 * math.sqrt(2 * dp / 845.0)), rel=1e-12)
    rho80 = 845.0 * (1 - 7e-4 * 40.0)
    assert modevalve.restrictor_area_for_flow(q, dp, NOMINAL, 353.15) == pytest.approx(
        q / (0.61 * math.sqrt(2 * dp / rho80)), rel=1e-12)


def test_supply_check_valve_drop_by_hand():
    """dp (1 + tanh(dp / 0.1 bar)) / 2: the full drop at 5 bar, ~0 for 5 bar of backflow, 0 at 0, and
    0.5e4 (1 + tanh 1) Pa at 0.1 bar."""
    assert _f(supply.check_valve_drop(5e5)) == pytest.approx(5e5, rel=1e-12)
    assert abs(_f(supply.check_valve_drop(-5e5))) < 1e-30
    assert _f(supply.check_valve_drop(0.0)) == 0.0
    assert _f(supply.check_valve_drop(1e4)) == pytest.approx(0.5e4 * (1 + math.tanh(1.0)), rel=1e-12)
