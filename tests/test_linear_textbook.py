"""The generic linear-analysis machinery against a small textbook valve-cylinder model with the EHSAModel contract.

The model (written here, independent of `workbench.model`) is Merritt's four-way under-lapped spool valve
("Hydraulic Control Systems", 1967, ch. 5) on an asymmetric cylinder with compressible chambers, an implicit
laminar+turbulent leak path (an algebraic variable, so z elimination is exercised), a first-order coil, a
second-order spool and a PI position loop. Its closed forms are what the tests check against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca
import control as ct
import numpy as np
import pytest

from bench_data.errors import BadInputError, ComputationError
from workbench.linear import analysis, transfer, trim, valve
from workbench.linear.spec import BAR, LPM, OperatingPoint, parse_sweep

# Textbook numbers: a 345 bar flight-control actuator class (plausible values, consistent with DESIGN.md).
NOMINAL = {
    "Cd": 0.61,  # sharp-edged orifice discharge coefficient (Merritt 1967, sec. 3.3)
    "w": 2.0e-3,  # m, port width (area gradient)
    "U": 5.0e-6,  # m, under-lap per edge
    "rho": 850.0,  # kg/m^3, MIL-PRF-83282 class oil
    "beta": 1.4e9,  # Pa, effective bulk modulus
    "A1": 3.0e-3,  # m^2, piston area, extension side
    "A2": 2.5e-3,  # m^2, annulus area
    "V01": 2.0e-4,  # m^3, chamber 1 volume at mid stroke (incl. lines)
    "V02": 1.8e-4,  # m^3, chamber 2 volume at mid stroke
    "m": 60.0,  # kg, rod + moving mass
    "b": 0.0,  # N s/m, viscous friction (ideal: none)
    "L_leak": 5.0e-3,  # m, leak path length
    "w_leak": 0.2,  # m, leak path width (piston circumference)
    "h_leak": 1.0e-6,  # m, seal gap
    "Cd_leak": 0.6,  # inlet/outlet discharge coefficient of the leak path
    "mu40": 0.0135,  # Pa s, viscosity at 40 degC
    "mu_slope": 0.025,  # 1/K, exponential viscosity-temperature slope
    "Cd_r": 0.6,  # restrictor discharge coefficient
    "coil_tau": 2.0e-3,  # s, coil L/R time constant
    "spool_gain": 2.0e-4 / 10e-3,  # m/A, spool travel per coil current (0.2 mm at 10 mA)
    "spool_wn": 2 * math.pi * 150.0,  # rad/s, spool natural frequency
    "spool_zeta": 0.7,
    "kp": 4.0,  # A/m, proportional position gain (4 mA per mm)
    "ki": 20.0,  # A/(m s), integral gain
    "deadband": 0.0,  # m
    "fault_leak": 0.0,  # unused severity (fault-name handling)
}
STATES = ("controller_integral", "coil_current_1", "spool_position", "spool_velocity",
          "rod_position", "rod_velocity", "p1", "p2")
INPUTS = ("position_command", "supply_pressure", "return_pressure", "load_force", "oil_temperature",
          "restrictor_area")
OUTPUTS = ("rod_position", "rod_velocity", "spool_position", "p1", "p2", "delta_p", "coil_current_1",
           "metering_flow_1", "metering_flow_2", "leak_flow", "piston_force")
EPS_OPEN = 1e-9  # m, smoothing of the port openings (<< U)


def _pos(a):
    return 0.5 * (a + ca.sqrt(a * a + EPS_OPEN**2))


def _orifice(area, dp, rho):
    """Q = Cd A sqrt(2 dp / rho), signed and smooth at dp = 0 (1 Pa regularisation)."""
    return area * ca.sqrt(2.0 / rho) * dp / (dp * dp + 1.0) ** 0.25


@dataclass(frozen=True)
class TextbookParams:
    values: dict = field(default_factory=lambda: dict(NOMINAL))

    def replace(self, **kw) -> TextbookParams:
        return replace(self, values={**self.values, **kw})


@dataclass(frozen=True)
class TextbookModel:
    x: ca.SX
    z: ca.SX
    u: ca.SX
    p: ca.SX
    ode: ca.SX
    alg: ca.SX
    y: ca.SX
    state_names: tuple
    alg_names: tuple
    input_names: tuple
    param_names: tuple
    output_names: tuple

    def initial_state(self, params, u0):
        pm = 0.5 * (u0[1] + u0[2])
        x0 = np.zeros(len(STATES))
        x0[STATES.index("rod_position")] = u0[0]
        x0[STATES.index("p1")] = x0[STATES.index("p2")] = pm
        return x0


def build_textbook() -> TextbookModel:
    names = tuple(NOMINAL)
    p = ca.SX.sym("p", len(names))
    P = {n: p[i] for i, n in enumerate(names)}
    x = ca.SX.sym("x", len(STATES))
    X = {n: x[i] for i, n in enumerate(STATES)}
    u = ca.SX.sym("u", len(INPUTS))
    U = {n: u[i] for i, n in enumerate(INPUTS)}
    q_leak = ca.SX.sym("leak_flow")
    ps, pr, p1, p2, xs = U["supply_pressure"], U["return_pressure"], X["p1"], X["p2"], X["spool_position"]
    e = U["position_command"] - X["rod_position"]
    i_cmd = P["kp"] * e + X["controller_integral"]
    cd_w = P["Cd"] * P["w"]
    open_plus, open_minus = cd_w * _pos(P["U"] + xs), cd_w * _pos(P["U"] - xs)  # P->1 and 2->T; P->2 and 1->T
    q1 = _orifice(open_plus, ps - p1, P["rho"]) - _orifice(open_minus, p1 - pr, P["rho"])
    q2 = _orifice(open_minus, ps - p2, P["rho"]) - _orifice(open_plus, p2 - pr, P["rho"])
    mu = P["mu40"] * ca.exp(-P["mu_slope"] * (U["oil_temperature"] - 313.15))
    r_lam = 12 * mu * P["L_leak"] / (P["w_leak"] * P["h_leak"] ** 3)
    r_turb = P["rho"] / (2 * (P["Cd_leak"] * P["w_leak"] * P["h_leak"]) ** 2)
    alg = r_lam * q_leak + 2 * r_turb * q_leak * ca.sqrt(q_leak**2 + 1e-16) - (p1 - p2)
    q_r = _orifice(P["Cd_r"] * U["restrictor_area"], p1 - p2, P["rho"])
    v, xr = X["rod_velocity"], X["rod_position"]
    ode = ca.vertcat(
        P["ki"] * e,
        (i_cmd - X["coil_current_1"]) / P["coil_tau"],
        X["spool_velocity"],
        P["spool_wn"] ** 2 * (P["spool_gain"] * X["coil_current_1"] - xs)
        - 2 * P["spool_zeta"] * P["spool_wn"] * X["spool_velocity"],
        v,
        (P["A1"] * p1 - P["A2"] * p2 - U["load_force"] - P["b"] * v) / P["m"],
        P["beta"] / (P["V01"] + P["A1"] * xr) * (q1 - P["A1"] * v - q_leak - q_r),
        P["beta"] / (P["V02"] - P["A2"] * xr) * (q2 + P["A2"] * v + q_leak + q_r),
    )
    y = ca.vertcat(xr, v, xs, p1, p2, p1 - p2, X["coil_current_1"], q1, q2, q_leak, P["A1"] * p1 - P["A2"] * p2)
    return TextbookModel(x, q_leak, u, p, ode, alg, y, STATES, ("leak_flow",), INPUTS, names, OUTPUTS)


MODEL = build_textbook()
PARAMS = TextbookParams()
PS, PR = 345 * BAR, 5 * BAR


def null_load(params=PARAMS, ps=PS, pr=PR) -> float:
    """The load that puts both chambers at (ps + pr)/2 with the spool centred: Merritt's null condition."""
    return (params.values["A1"] - params.values["A2"]) * 0.5 * (ps + pr)


def op(**kw) -> OperatingPoint:
    base = {"supply_pressure": PS, "return_pressure": PR, "load_force": null_load(), "seal_gap": 1e-9}
    return OperatingPoint(**{**base, **kw})


# --- trim ---------------------------------------------------------------------------------------------------


def test_trim_is_an_equilibrium_at_the_requested_position_and_load():
    t = trim.trim(MODEL, PARAMS, op(rod_position=0.01, load_fraction=0.3, load_force=None, seal_gap=2e-6))
    f = ca.Function("f", [MODEL.x, MODEL.z, MODEL.u, MODEL.p], [MODEL.ode, MODEL.alg])
    ode, alg = (np.array(v.full()).ravel() for v in f(t.x, t.z, t.u, t.p))
    assert np.max(np.abs(ode[4:6])) < 1e-9 and abs(alg[0]) < 1e-3  # m/s, m/s^2, Pa
    assert t.state("rod_position") == pytest.approx(0.01, abs=1e-12)
    # force balance: A1 p1 - A2 p2 = 30 % of the stall force A1 ps - A2 pr
    v = PARAMS.values
    stall = v["A1"] * PS - v["A2"] * PR
    assert v["A1"] * t.state("p1") - v["A2"] * t.state("p2") == pytest.approx(0.3 * stall, rel=1e-9)
    # the integrator holds the current that opens the spool enough to feed the leak
    assert t.state("spool_position") > 0


def test_trim_refuses_a_load_beyond_stall():
    with pytest.raises(BadInputError, match="^load: 105 % is at or beyond stall"):
        trim.trim(MODEL, PARAMS, op(load_fraction=1.05, load_force=None))
    stall = PARAMS.values["A1"] * PS - PARAMS.values["A2"] * PR
    with pytest.raises(BadInputError, match="^load: .* N is at or beyond stall"):
        trim.trim(MODEL, PARAMS, op(load_force=1.01 * stall))


def test_trim_without_equilibrium_is_a_computation_error():
    # with no controller gain nothing moves the spool: the leak drains the loaded chamber and the rod drifts
    # at a constant speed, which is no equilibrium
    params = PARAMS.replace(kp=0.0, ki=0.0)
    with pytest.raises(ComputationError, match="^no equilibrium found at ps=345 bar, load=30 % stall"):
        trim.trim(MODEL, params, op(load_fraction=0.3, load_force=None, seal_gap=5e-6))


def test_leak_flow_is_converted_to_the_gap_that_passes_it_at_270_bar():
    v = PARAMS.values
    gap = trim.seal_gap_for_flow(MODEL, PARAMS, trim.apply_operating_point(MODEL, PARAMS, op())[0], 3.0 * LPM)
    # Eq. 5 of the seed with both turbulent resistances equal: dp = Rl Q + 2 Rt Q^2, solved for Q
    r_lam = 12 * v["mu40"] * v["L_leak"] / (v["w_leak"] * gap**3)
    r_turb = v["rho"] / (2 * (v["Cd_leak"] * v["w_leak"] * gap) ** 2)
    dp = 270 * BAR
    q = (-r_lam + math.sqrt(r_lam**2 + 8 * r_turb * dp)) / (4 * r_turb)
    assert q == pytest.approx(3.0 * LPM, rel=1e-9)


# --- Merritt's closed forms at null --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def null_trim():
    return trim.trim(MODEL, PARAMS, op())


def test_valve_coefficients_match_merritt_at_null(null_trim):
    v = PARAMS.values
    dp = PS - PR
    vc = valve.valve_coefficients(MODEL, null_trim)
    assert vc.Kq == pytest.approx(2 * v["Cd"] * v["w"] * math.sqrt(dp / v["rho"]), rel=0.02)  # Merritt 5-53
    assert vc.Kc == pytest.approx(v["Cd"] * v["w"] * v["U"] / math.sqrt(v["rho"] * dp), rel=0.02)  # 5-54
    assert vc.Kp == pytest.approx(2 * dp / v["U"], rel=0.02)  # 5-55


def test_hydraulic_stiffness_and_natural_frequency_match_the_asymmetric_cylinder(null_trim):
    v = PARAMS.values
    k_h = v["beta"] * (v["A1"] ** 2 / v["V01"] + v["A2"] ** 2 / v["V02"])
    mode = valve.hydraulic_mode(MODEL, null_trim)
    assert mode.stiffness == pytest.approx(k_h, rel=0.02)
    assert mode.omega_h == pytest.approx(math.sqrt(k_h / v["m"]), rel=0.02)
    assert mode.mass == pytest.approx(v["m"], rel=1e-9)
    # and the lightly damped pole pair of spool -> rod velocity sits there (python-control's poles)
    poles = transfer.spool_to_rod_velocity(MODEL, null_trim).poles()
    assert np.max(np.abs(poles)) == pytest.approx(mode.omega_h, rel=0.02)


def test_hydraulic_damping_matches_merritt_for_a_symmetric_cylinder():
    params = PARAMS.replace(A2=PARAMS.values["A1"], V02=PARAMS.values["V01"], U=2e-5)
    v = params.values
    tp = trim.trim(MODEL, params, op(load_force=0.0))
    kc = valve.valve_coefficients(MODEL, tp).Kc
    vt = v["V01"] + v["V02"]
    # zeta_h = Kc / A sqrt(beta m / Vt) (Merritt eq. 6-43 with no viscous friction)
    zeta = kc / v["A1"] * math.sqrt(v["beta"] * v["m"] / vt)
    assert valve.hydraulic_mode(MODEL, tp).zeta_h == pytest.approx(zeta, rel=0.02)


def test_blocked_rod_pressure_gain_is_the_valve_pressure_gain_without_leakage(null_trim):
    kp_system = ct.dcgain(transfer.spool_to_delta_p_blocked(MODEL, null_trim))
    assert kp_system == pytest.approx(valve.valve_coefficients(MODEL, null_trim).Kp, rel=1e-3)


def test_current_to_spool_is_the_second_stage_alone(null_trim):
    g = transfer.current_to_spool(MODEL, null_trim)
    v = PARAMS.values
    assert set(g.state_labels) == {"spool_position", "spool_velocity"}  # the coil and controller cut off
    assert ct.dcgain(g) == pytest.approx(v["spool_gain"], rel=1e-9)
    wn, zeta, _ = ct.damp(g, doprint=False)
    assert wn[0] == pytest.approx(v["spool_wn"], rel=1e-9) and zeta[0] == pytest.approx(v["spool_zeta"], rel=1e-9)


# --- the loop -----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def loaded_trim():
    return trim.trim(MODEL, PARAMS, op(load_fraction=0.3, load_force=None, seal_gap=3e-6))


def test_loop_transfer_closes_into_the_closed_loop(loaded_trim):
    L = transfer.loop_transfer(MODEL, loaded_trim)
    T = transfer.closed_loop(MODEL, loaded_trim)
    closed = ct.feedback(L, 1)
    omega = np.logspace(-1, 4, 40)
    a = np.ravel(ct.frequency_response(closed, omega).complex)
    b = np.ravel(ct.frequency_response(T, omega).complex)
    assert np.max(np.abs(a - b) / np.abs(b)) < 1e-8


def test_margins_are_where_an_independent_evaluation_of_the_loop_says(loaded_trim):
    L = transfer.loop_transfer(MODEL, loaded_trim)
    m = analysis.margins(L)

    def loop_at(omega):  # C (jw I - A)^-1 B with numpy
        A, B, C = np.asarray(L.A), np.asarray(L.B), np.asarray(L.C)
        return complex((C @ np.linalg.solve(1j * omega * np.eye(A.shape[0]) - A, B))[0, 0])

    at_gc = loop_at(2 * math.pi * m["gain_crossover_hz"])
    assert abs(at_gc) == pytest.approx(1.0, rel=1e-6)
    assert (math.degrees(np.angle(at_gc)) + 180.0) % 360.0 == pytest.approx(m["phase_margin_deg"], abs=1e-4)
    at_pc = loop_at(2 * math.pi * m["phase_crossover_hz"])
    assert abs(at_pc.imag) < 1e-6 * abs(at_pc) and at_pc.real < 0
    assert -20 * math.log10(abs(at_pc)) == pytest.approx(m["gain_margin_db"], abs=1e-6)


def test_linear_step_matches_the_nonlinear_model_for_a_small_step(loaded_trim):
    step = 0.01e-3  # m: the first spool excursion (kp step spool_gain = 0.8 um) stays inside the 5 um under-lap
    times = np.linspace(0.0, 1.5, 301)
    nonlinear = analysis.nonlinear_step(MODEL, loaded_trim, step, times)
    linear = ct.step_response(transfer.closed_loop(MODEL, loaded_trim), T=times).outputs.ravel() * step
    assert np.max(np.abs(linear - nonlinear)) < 0.05 * step
    assert nonlinear[-1] == pytest.approx(step, rel=0.05)  # and it is a real response, not two zeros


# --- leakage ------------------------------------------------------------------------------------------------


def test_pressure_gain_falls_and_the_feature_rises_with_leakage():
    base = op(load_fraction=0.3, load_force=None, seal_gap=None)
    spec = parse_sweep("leak=0:6 L/min:13")
    points = analysis.sweep(MODEL, PARAMS, base, spec)
    kp = np.array([pt.summary.Kp_system for pt in points])
    feature = np.array([pt.summary.leak_feature for pt in points])
    assert np.all(np.diff(kp) < 0) and kp[-1] < 0.1 * kp[0]
    assert np.all(np.diff(feature) > 0)
    # seed Fig. 7: linear in the leak once the leak dominates (here beyond 1 L/min), correlation > 0.999
    assert np.corrcoef(np.array(spec.values)[2:], feature[2:])[0, 1] > 0.999


def test_pressure_gain_sensitivity_to_leakage_agrees_between_a_sweep_and_a_point():
    base = op(load_fraction=0.3, load_force=None, seal_gap=None)
    spec = parse_sweep("leak=2.75:3.25 L/min:3")
    kp = [pt.summary.Kp_system for pt in analysis.sweep(MODEL, PARAMS, base, spec)]
    along = analysis.pressure_gain_sensitivity(np.array(spec.values), np.array(kp))[1]
    at_point = analysis.pressure_gain_leak_sensitivity(MODEL, PARAMS, base.replace(leak_flow=3 * LPM))
    assert at_point < 0 and at_point == pytest.approx(along, rel=0.02)


def test_dynamic_stiffness_is_infinite_at_dc_and_the_mass_at_high_frequency(loaded_trim):
    # the integrator holds any static load; far above every mode the load only sees the mass: |F/x| = m w^2
    omega = np.array([1e-3, 3e5])  # rad/s
    k = transfer.dynamic_stiffness(MODEL, loaded_trim, omega)
    assert k[0] > 1e3 * transfer.dynamic_stiffness(MODEL, loaded_trim, np.array([10.0]))[0]
    assert k[1] == pytest.approx(PARAMS.values["m"] * omega[1] ** 2, rel=0.01)
