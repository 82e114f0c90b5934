"""The linear analysis of the EHSA model itself (`workbench.model`): Merritt's closed forms at textbook
conditions, the linear step against the nonlinear model, and the leakage trends of the seed's figure 7."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from bench_data.errors import BadInputError
from workbench.linear import analysis, transfer, trim, valve
from workbench.linear.spec import BAR, LPM, OperatingPoint, parse_at, parse_sweep
from workbench.model import leakage
from workbench.model.ehsa import ModelConfig, build_model
from workbench.model.parameters import ParameterSet

PS, PR = 345 * BAR, 5 * BAR  # absolute

#: Textbook conditions by parameter choice (no model switch needed): constant bulk modulus (no pressure slope,
#: no entrained air, the reference temperature), constant Cd (a vanishing critical flow number puts
#: tanh(2 lambda / lambda_crit) at 1), no radial clearance, a stated 5 um under-lap, no viscous friction or
#: damping, rigid links and mounts (Coulomb friction and the dead-band are zeroed by the analysis itself).
TEXTBOOK = {
    "bulk_modulus_pressure_slope": 0.0, "air_fraction": 0.0, "valve_critical_flow_number": 1e-6,
    "spool_radial_clearance": 1e-10, "spool_underlap": 5e-6, "actuator_viscous_friction": 0.0,
    "bench_damping": 0.0, "link_damping": 0.0, "attachment_damping": 0.0, "link_stiffness": 1e12,
    "attachment_stiffness": 1e12,
}


@pytest.fixture(scope="module")
def single():
    return build_model(ModelConfig(standby=False))


@pytest.fixture(scope="module")
def textbook_params():
    nominal = ParameterSet.nominal()
    values = nominal.values.copy()
    for name, value in TEXTBOOK.items():
        values[nominal.index(name)] = value
    return nominal.with_values(values)  # outside production bounds on purpose: no bound check here


@pytest.fixture(scope="module")
def null_trim(single, textbook_params):
    p = textbook_params
    load = (p["piston_area_extend"] - p["piston_area_retract"]) * 0.5 * (PS + PR)  # p1 = p2 = (ps + pr)/2
    op = OperatingPoint(supply_pressure=PS, return_pressure=PR, load_force=load, seal_gap=trim.MIN_GAP,
                        oil_temperature=p["oil_temperature_ref"])
    return trim.trim(single, textbook_params, op)


def test_the_trim_is_merritts_null(single, null_trim):
    assert null_trim.state("p1") == pytest.approx(0.5 * (PS + PR), rel=1e-5)
    assert null_trim.state("p2") == pytest.approx(0.5 * (PS + PR), rel=1e-5)
    assert abs(null_trim.state("x_spool")) < 1e-9  # m, against the 5 um under-lap


def test_valve_coefficients_match_merritt_on_the_ehsa_model(single, textbook_params, null_trim):
    p = textbook_params
    cd, w, u, rho = (p[n] for n in ("valve_discharge_coefficient", "spool_port_width", "spool_underlap",
                                    "oil_density_ref"))
    dp = PS - PR
    vc = valve.valve_coefficients(single, null_trim)
    # the land area is w * opening and Q = Cd A sqrt(2 dp / rho) per land, each land at (ps - pr)/2:
    assert vc.Kq == pytest.approx(2 * cd * w * math.sqrt(dp / rho), rel=0.02)  # Merritt eq. 5-53
    assert vc.Kc == pytest.approx(cd * w * u / math.sqrt(rho * dp), rel=0.02)  # Merritt eq. 5-54
    assert vc.Kp == pytest.approx(2 * dp / u, rel=0.02)  # Merritt eq. 5-55


def test_hydraulic_stiffness_and_frequency_match_the_asymmetric_cylinder(single, textbook_params, null_trim):
    p = textbook_params
    a1, a2 = p["piston_area_extend"], p["piston_area_retract"]
    v1 = p["dead_volume_1"] + a1 * p["stroke_half"]  # mid stroke
    v2 = p["dead_volume_2"] + a2 * p["stroke_half"]
    k_h = p["bulk_modulus_ref"] * (a1**2 / v1 + a2**2 / v2)
    mass = p["rod_mass"] + p["bench_mass"]
    mode = valve.hydraulic_mode(single, null_trim)
    assert mode.stiffness == pytest.approx(k_h, rel=0.02)
    assert mode.omega_h == pytest.approx(math.sqrt(k_h / mass), rel=0.02)
    # the model's own lowest oscillatory pole pair (spool -> rod velocity) sits at that frequency
    assert mode.omega_mode == pytest.approx(math.sqrt(k_h / mass), rel=0.02)


@pytest.fixture(scope="module")
def nominal_model():
    return build_model(ModelConfig())


@pytest.fixture(scope="module")
def loaded(nominal_model):
    op = parse_at("ps=345 bar, load=30 %, x=0 mm, leak=3 L/min, T=40 degC")
    return trim.trim(nominal_model, ParameterSet.nominal(), op)


def test_linear_step_matches_the_nonlinear_ehsa_for_a_small_step(nominal_model, loaded):
    step = 0.01e-3  # m: keeps the spool excursion (~0.3 um) well inside the metering edge's rounding
    times = np.linspace(0.0, 1.0, 201)
    nonlinear = analysis.nonlinear_step(nominal_model, loaded, step, times)
    linear = ct.step_response(transfer.closed_loop(nominal_model, loaded), T=times).outputs.ravel() * step
    assert np.max(np.abs(linear - nonlinear)) < 0.05 * step
    assert nonlinear[-1] == pytest.approx(step, rel=0.1)


def test_pressure_gain_falls_and_the_feature_rises_with_leakage_on_the_ehsa(nominal_model):
    base = parse_at("ps=345 bar, load=30 %, x=0 mm, T=40 degC")
    points = analysis.sweep(nominal_model, ParameterSet.nominal(), base, parse_sweep("leak=0:6 L/min:5"))
    kp = np.array([pt.summary.Kp_system for pt in points])
    feature = np.array([pt.summary.leak_feature for pt in points])
    assert np.all(np.diff(kp) < 0) and kp[-1] < 0.1 * kp[0]
    assert np.all(np.diff(feature) > 0)
    # seed Fig. 7: linear in the leakage once it dominates the healthy seal
    assert np.corrcoef(np.array(parse_sweep("leak=0:6 L/min:5").values)[1:], feature[1:])[0, 1] > 0.999


def test_leak_flow_becomes_the_gap_the_model_helper_gives(nominal_model):
    nominal = ParameterSet.nominal()
    gap = trim.seal_gap_for_flow(nominal_model, nominal, nominal.values, leakage.DETECTION_LEAK_FLOW)
    assert gap == pytest.approx(leakage.gap_for_leak_flow(leakage.DETECTION_LEAK_FLOW, nominal), rel=1e-6)
    assert trim.leak_flow_at_reference(nominal_model, nominal.replace(h_leak=gap).values) == pytest.approx(
        3.03 * LPM, rel=1e-6)


def test_load_beyond_stall_and_unknown_fault_are_refused(nominal_model):
    nominal = ParameterSet.nominal()
    with pytest.raises(BadInputError, match="^load: 100 % is at or beyond stall"):
        trim.trim(nominal_model, nominal, OperatingPoint(load_fraction=1.0))
    stall = nominal["piston_area_extend"] * 345e5 - nominal["piston_area_retract"] * 5e5  # N, A1 ps - A2 pr
    with pytest.raises(BadInputError, match=r"^load: 155000 N is at or beyond stall \(153350 N extending"):
        trim.trim(nominal_model, nominal, parse_at("load=155 kN, ps=345 bar, pr=5 bar"))
    assert stall == pytest.approx(153350.0)
    with pytest.raises(BadInputError, match="^fault_magnet: value 2 .* outside its bounds"):
        trim.trim(nominal_model, nominal, OperatingPoint(faults={"fault_magnet": 2.0}))


def test_the_loop_broken_at_the_error_closes_into_the_ehsa_closed_loop(nominal_model, loaded):
    # the EHSA controller acts on command - measured position only, so L = (A + B_r C_m, B_r, C_m) is exact
    L = transfer.loop_transfer(nominal_model, loaded)
    T = transfer.closed_loop(nominal_model, loaded)
    omega = np.logspace(-1, 3.5, 30)
    a = np.ravel(ct.frequency_response(ct.feedback(L, 1), omega).complex)
    b = np.ravel(ct.frequency_response(T, omega).complex)
    assert np.max(np.abs(a - b) / np.abs(b)) < 1e-6


def test_omega_h_and_zeta_h_are_one_lightly_damped_pole_pair_of_the_nominal_unit():
    """Issue 20: the headline frequency and damping describe the same mode. With the nominal (compliant) links
    the rigid-link formula sqrt(K_h/m) sits well above that mode; it is kept apart as omega_h_rigid."""
    model = build_model(ModelConfig())
    tp = trim.trim(model, ParameterSet.nominal(), parse_at("ps=345 bar, load=30 %, x=0 mm, T=40 degC"))
    mode = valve.hydraulic_mode(model, tp)
    poles = transfer.spool_to_rod_velocity(model, tp).poles()
    pair = poles[np.argmin(np.abs(np.abs(poles) - mode.omega_h))]
    # that pole's own natural frequency and damping ratio (s = -zeta wn + j wn sqrt(1 - zeta^2))
    assert abs(pair) == pytest.approx(mode.omega_h, rel=1e-9)
    assert -pair.real / abs(pair) == pytest.approx(mode.zeta_h, rel=1e-6)
    assert abs(pair.imag) > 0 and mode.zeta_h < 0.3  # oscillatory and lightly damped
    # it is the lowest oscillatory pair, and the formula value is a different (higher) number
    oscillatory = poles[poles.imag > 1e-6]
    assert mode.omega_h == pytest.approx(np.min(np.abs(oscillatory)), rel=1e-9)
    assert mode.omega_h_rigid == pytest.approx(math.sqrt(mode.stiffness / mode.mass), rel=1e-12)
    assert mode.omega_h_rigid > 1.5 * mode.omega_h
