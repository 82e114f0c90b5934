"""Hand-computed cases for the servo-valve functions that `make mutation` found untested (issue 23, item 3).

mutmut reported every mutant of the first stage (coils, nozzle, feedback spring, jet pipe, jet and receivers)
and of the spool balance as "no tests": those functions were reached only through model builds outside the
mutation selection. Each test here evaluates one function's stated law by hand (or, for the receiver overlap,
by an independent area integral), with the fault parameters switched on so every factor counts.
docs/TESTING.md lists the scores before and after.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from tests.test_oracle_constitutive import _coenergy
from workbench.model import servovalve
from workbench.model.parameters import ParameterSet

NOMINAL = ParameterSet.nominal().as_dict()
# every fault active (values inside their parameter bounds), so a factor (1 - fault) cannot be dropped unseen
FAULTY = {**NOMINAL, "fault_winding_short": 0.25, "fault_magnet": 0.1, "fault_jet_pipe_distortion": 3e-6,
          "fault_feedback_spring": 0.2, "fault_jet_pipe_blockage": 0.3}
RHO = 845.0  # kg/m^3, the fluid at 40 degC (parameter value, passed explicitly)


def _f(x) -> float:
    return float(x)


def test_coil_currents_follow_eq_1_with_the_shorted_turns():
    """Eq. 1 by hand: L di_k/dt = V_k - R_k i_k with R_1 = R_s (1 - W_s) (200 ohm, 0.1 H, W_s = 0.25)."""
    d1, d2 = servovalve.coil_derivatives(2.0, -1.5, 4e-3, -3e-3, FAULTY)
    assert _f(d1) == pytest.approx((2.0 - 200.0 * 0.75 * 4e-3) / 0.1, rel=1e-12)
    assert _f(d2) == pytest.approx((-1.5 - 200.0 * -3e-3) / 0.1, rel=1e-12)


def test_nozzle_spring_and_jet_pipe_balance_by_hand():
    """y_n = l theta + y_dist; F_fb = k_fb (1 - fault) (x_s - y_n); Eq. 2:
    I theta'' = Tm - k_jp theta - c_jp omega + l F_fb (l 15 mm, k_fb 17 kN/m, k_jp 31 N m/rad, c_jp 2.8e-3,
    I 1.5e-6 kg m^2)."""
    theta, x_s = 2e-3, 40e-6
    y_n = servovalve.nozzle_displacement(theta, FAULTY)
    assert _f(y_n) == pytest.approx(0.015 * 2e-3 + 3e-6, rel=1e-12)
    f_fb = servovalve.feedback_spring_force(x_s, _f(y_n), FAULTY)
    assert _f(f_fb) == pytest.approx(17000.0 * 0.8 * (40e-6 - 33e-6), rel=1e-12)
    tm, omega = -0.012, 0.7
    acc = servovalve.jet_pipe_acceleration(tm, theta, omega, _f(f_fb), FAULTY)
    assert _f(acc) == pytest.approx((tm - 31.0 * theta - 2.8e-3 * omega + 0.015 * _f(f_fb)) / 1.5e-6, rel=1e-12)


def test_jet_flow_is_the_orifice_law_of_the_partly_blocked_nozzle():
    """Q_jet = Cd pi r^2 (1 - blockage) sqrt(2 dp / rho) (Cd 0.9, r 0.1 mm, blockage 0.3); the jet pressure is
    floored smoothly at 1 bar: at dp = 0 it reads 1e5 + ramp(-1e5, 1e5) = 1e5 (1 + (sqrt(2) - 1) / 2) Pa."""
    ps, pr = 210e5, 5e5
    q, dps = servovalve.jet_flow(ps, pr, RHO, FAULTY)
    assert _f(dps) == pytest.approx(ps - pr, rel=1e-5)
    assert _f(q) == pytest.approx(0.9 * math.pi * 1e-8 * 0.7 * math.sqrt(2 * (ps - pr) / RHO), rel=1e-5)
    _, floor = servovalve.jet_flow(5e5, 5e5, RHO, FAULTY)
    assert _f(floor) == pytest.approx(1e5 * (1 + (math.sqrt(2) - 1) / 2), rel=1e-12)


def _overlap_by_area(u: float) -> float:
    """(A_1 - A_2) / (pi r^2) of a round jet of radius 1 centred at u over the half-planes s > 0 and s < 0,
    integrated numerically (chord length 2 sqrt(1 - s^2))."""
    if abs(u) >= 1:
        return math.copysign(1.0, u)
    inside, _ = quad(lambda s: 2.0 * math.sqrt(1.0 - s * s), -u, 1.0)
    return 2.0 * inside / math.pi - 1.0


@pytest.mark.parametrize("u", [0.02, 0.1, 0.3, 0.5, -0.3, 2.0, -3.0, 5.0])
def test_receiver_overlap_against_the_area_integral(u):
    """The normalised overlap difference against the integrated jet area: within 0.2 % of the area at |u| <= 0.1
    (the small-signal slope 4/pi is exact), within 5 % up to |u| = 0.5 (the stated smooth-saturation error;
    measured 1.5 % at 0.3, 4.0 % at 0.5, but 7.1 % at 0.7 where the module doc claims < 5 %: docs/TESTING.md
    findings), and saturated to within 1e-3 beyond |u| = 2."""
    r = 1e-4
    got = _f(servovalve.receiver_overlap_difference(u * r, r))
    ref = _overlap_by_area(u)
    tol = 2e-3 if abs(u) <= 0.1 else (5e-2 if abs(u) < 1 else 1e-3)
    assert got == pytest.approx(ref, rel=tol)
    assert math.copysign(1.0, got) == math.copysign(1.0, u)


def test_control_pressure_is_the_blocked_recovery_minus_the_receiver_drop():
    """pv1 - pv2 = -eta dps (1 - b) * overlap(y_n) - 2 R A_s x_s', R = eta dps (1 - b) / (fraction Q_jet)
    (eta 0.8, fraction 0.5, A_s 9.6 mm^2, blockage 0.3). At y_n = 0 only the receiver drop of a moving spool is
    left; at a saturated nozzle (y_n = -3 r) with the spool at rest, the full blocked recovery pushes x_s > 0."""
    ps, pr, v = 210e5, 5e5, 2e-3
    dps = ps - pr
    q_jet = 0.9 * math.pi * 1e-8 * 0.7 * math.sqrt(2 * dps / RHO)
    dp_blocked = 0.8 * dps * 0.7
    resistance = dp_blocked / (0.5 * q_jet)
    moving = servovalve.control_pressure_difference(0.0, v, ps, pr, RHO, FAULTY)
    assert _f(moving) == pytest.approx(-2 * resistance * 9.6e-6 * v, rel=1e-4)
    y_n = -3e-4
    held = servovalve.control_pressure_difference(y_n, 0.0, ps, pr, RHO, FAULTY)
    assert _f(held) == pytest.approx(dp_blocked, rel=1e-4)
    both = servovalve.control_pressure_difference(y_n, v, ps, pr, RHO, FAULTY)
    assert _f(both) == pytest.approx(dp_blocked - 2 * resistance * 9.6e-6 * v, rel=1e-4)


def test_spool_force_balance_and_its_friction_width_by_hand():
    """Eq. 3 right-hand side: (pv1 - pv2) A_s - F_fb - c x_s' - F_f - F_c tanh(x_s' / 0.1 mm/s) + stop
    (A_s 9.6 mm^2, c 2 N s/m, F_c 0.3 N), inside the stroke (no stop force)."""
    dp, f_fb, x, f_flow = 30e5, 1.2, 100e-6, 0.8
    for v in (0.01, 5e-5, -2e-5):
        got = _f(servovalve.spool_force(dp, f_fb, x, v, f_flow, NOMINAL))
        ref = dp * 9.6e-6 - f_fb - 2.0 * v - f_flow - 0.3 * math.tanh(v / 1e-4)
        assert got == pytest.approx(ref, rel=1e-9, abs=1e-9)


def test_spool_end_stops_by_hand():
    """Sleeve stops at +-0.5 mm: -1e6 N/m * softplus(x -+ s, 2 um); 10 um past the stop the force is
    -1e6 * 2e-6 * ln(1 + e^5) = -10.0 N, restoring at both ends; inside the stroke it vanishes."""
    s = NOMINAL["spool_stroke"]
    push = -1e6 * 2e-6 * math.log1p(math.exp(5.0))
    assert _f(servovalve.spool_stop_force(s + 10e-6, NOMINAL)) == pytest.approx(push, rel=1e-9)
    assert _f(servovalve.spool_stop_force(-s - 10e-6, NOMINAL)) == pytest.approx(-push, rel=1e-9)
    assert abs(_f(servovalve.spool_stop_force(0.3e-3, NOMINAL))) < 1e-30
    # and in the spool balance the stop adds to the other forces
    total = _f(servovalve.spool_force(0.0, 0.0, s + 10e-6, 0.0, 0.0, NOMINAL))
    assert total == pytest.approx(push, rel=1e-9)


@pytest.mark.parametrize("i1_ma, i2_ma, theta_mrad", [(5.0, 5.0, 0.0), (8.0, -2.0, 1.0), (-4.0, 6.0, -2.5)])
def test_torque_motor_with_a_shorted_coil_and_a_weak_magnet_is_the_coenergy_derivative(i1_ma, i2_ma, theta_mrad):
    """The coenergy oracle of test_oracle_constitutive with the faults: the magnet flux PhiP (1 - 0.1) and
    ampere-turns -N ((1 - 0.25) i1 + i2) (coil 1 loses its shorted turns). Absolute tolerance 5e-6 N m: the
    model's smooth gap floor shifts each gap torque (~1e-2 N m) by ~5e-5 relative, and the two nearly cancel
    in the mixed-current case."""
    i1, i2, theta = i1_ma * 1e-3, i2_ma * 1e-3, theta_mrad * 1e-3
    params = {**FAULTY, "magnet_flux": FAULTY["magnet_flux"] * 0.9}
    nc = -FAULTY["coil_turns"] * (0.75 * i1 + i2)
    h = 1e-7
    expected = (_coenergy(theta + h, nc, params) - _coenergy(theta - h, nc, params)) / (2 * h)
    got = _f(servovalve.torque_motor_torque(i1, i2, theta, FAULTY))
    assert got == pytest.approx(expected, rel=1e-3, abs=5e-6)


def test_torque_motor_gap_floor_when_the_armature_reaches_a_pole():
    """With the armature at a pole (a theta = g) the closing gap is floored smoothly at
    0.05 g + ramp(g - a theta - 0.05 g, 0.01 g) = 0.05 g + 0.5 (-0.05 g + sqrt(0.0025 + 0.0001) g): the torque is
    the coenergy law with that gap, finite."""
    a, g, ag = NOMINAL["torque_motor_arm"], NOMINAL["torque_motor_air_gap"], NOMINAL["torque_motor_gap_area"]
    theta = g / a
    g_close = 0.05 * g + 0.5 * (-0.05 * g + math.sqrt(0.0025 + 0.0001) * g)
    g_open = 2 * g  # far from its floor: smax(2 g, 0.05 g, 0.01 g) = 2 g to 1e-6 relative
    phi, mu0 = NOMINAL["magnet_flux"], servovalve.MU0
    expected = a / (mu0 * ag) * ((phi * g) ** 2 / g_close**2 - (phi * g) ** 2 / g_open**2)
    got = _f(servovalve.torque_motor_torque(0.0, 0.0, theta, NOMINAL))
    assert np.isfinite(got)
    assert got == pytest.approx(expected, rel=1e-5)


def test_supply_lands_behind_the_check_valve_pass_no_backflow():
    """A chamber 20 bar above supply: without the check valve the P -> 1 land runs backwards (oil into the
    supply line), with it (supply.py: drop dp (1 + tanh(dp / 0.1 bar)) / 2) the land passes < 1e-9 of that;
    the return lands are not affected."""
    ps, pr, p1, p2, x = 200e5, 5e5, 220e5, 100e5, 50e-6
    nu = 14.3e-6
    q1_open, q2_open, _ = servovalve.metering_flows(x, ps, pr, p1, p2, RHO, nu, NOMINAL)
    q1_cv, q2_cv, _ = servovalve.metering_flows(x, ps, pr, p1, p2, RHO, nu, NOMINAL, check_valve=True)
    back, _ = servovalve.land(NOMINAL["spool_underlap"] + x, ps - p1, RHO, nu, NOMINAL)
    out, _ = servovalve.land(NOMINAL["spool_underlap"] - x, p1 - pr, RHO, nu, NOMINAL)
    assert _f(back) < 0  # the open supply land would run backwards
    assert _f(q1_open) == pytest.approx(_f(back) - _f(out), rel=1e-9)
    assert _f(q1_cv) == pytest.approx(-_f(out), rel=1e-6)  # only the leak to return is left
    assert _f(q2_cv) == pytest.approx(_f(q2_open), rel=1e-6)  # p2 < ps: the check valve is open


@pytest.mark.parametrize("u", [0.7, 1.0, 1.3])
def test_receiver_overlap_is_the_stated_fourth_order_saturation(u):
    """Regression pin of a design choice, evaluated by hand from the module's stated law (not an independent
    oracle): psi = (pi/2) ssat(2u/pi, 1, n = 4), ssat(x) = x / (1 + x^4)^(1/4), overlap (2/pi)(psi + sin(2 psi)/2).
    The order n = 4 keeps the derivative finite at full deflection; a sharper n (5, 8) fits the area integral
    better near |u| = 1 but is another law (at u = 1: 0.911 for n = 4, 0.919 for n = 5, 0.925 for n = 8)."""
    x = 2.0 * u / math.pi
    psi = 0.5 * math.pi * x / (1.0 + x**4) ** 0.25
    expected = (2.0 / math.pi) * (psi + 0.5 * math.sin(2.0 * psi))
    assert _f(servovalve.receiver_overlap_difference(u * 1e-4, 1e-4)) == pytest.approx(expected, rel=1e-12)
