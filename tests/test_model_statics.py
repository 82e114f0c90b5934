"""Static physics of the assembled model against closed forms (valve bridge, stall, no-load rate, stand-by
damping, Archard wear). Each check holds some states, solves the model's own equations for the others
(`partial_steady_state`) and compares with a formula derived by hand."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.model import ModelConfig, ParameterSet, build_model
from workbench.model.statics import partial_steady_state

MODEL = build_model(ModelConfig(standby=False, load="bench"))
NOMINAL = ParameterSet.nominal()


def _out(x, z, u, params, name):
    return MODEL.outputs(x, z, u, params)[name]


def _blocked(params, x_spool, u):
    """Chamber pressures with the rod held (blocked ports) and the spool held at x_spool."""
    x0, z0 = MODEL.initial_state(params, u)
    return partial_steady_state(MODEL, params, u, x0, free=["p1", "p2"], equations=["p1", "p2"],
                                fixed_si={"x_spool": x_spool, "v_spool": 0.0, "v_rod": 0.0, "v_cyl": 0.0},
                                z_base=z0)


def test_blocked_port_pressures_and_pressure_gain_match_the_bridge_formula():
    # turbulent lands (low critical flow number), small clearance, tight piston seal: the four-land bridge
    # with orifice areas w*sqrt(o^2 + rc^2) gives p1 = pr + (ps - pr) a/(a + b), a = (u+x)^2 + rc^2,
    # b = (u-x)^2 + rc^2, hence delta_p = 2 (ps - pr) u x / (u^2 + x^2 + rc^2) (Merritt 1967 ch. 5 for rc = 0).
    params = NOMINAL.replace(spool_underlap=5e-6, spool_radial_clearance=0.5e-6, valve_critical_flow_number=10,
                             h_leak=1e-6)
    u = MODEL.inputs()
    ps, pr = u[MODEL.input_index("supply_pressure")], u[MODEL.input_index("return_pressure")]
    un, rc = params["spool_underlap"], params["spool_radial_clearance"]
    for xs in (-3e-6, -1e-6, 0.0, 0.5e-6, 2e-6, 3e-6):
        x, z = _blocked(params, xs, u)
        a, b = (un + xs) ** 2 + rc**2, (un - xs) ** 2 + rc**2
        assert _out(x, z, u, params, "p1") == pytest.approx(pr + (ps - pr) * a / (a + b), abs=2e-3 * ps)
        assert _out(x, z, u, params, "p2") == pytest.approx(pr + (ps - pr) * b / (a + b), abs=2e-3 * ps)
    dx = 0.2e-6
    gain = (_out(*_blocked(params, dx, u), u, params, "delta_p")
            - _out(*_blocked(params, -dx, u), u, params, "delta_p")) / (2 * dx)
    assert gain == pytest.approx(2 * (ps - pr) * un / (un**2 + rc**2), rel=5e-3)


def test_stall_force_is_supply_times_area():
    u = MODEL.inputs()
    ps, pr = u[MODEL.input_index("supply_pressure")], u[MODEL.input_index("return_pressure")]
    x, z = _blocked(NOMINAL, 0.38e-3, u)  # rated spool opening, rod blocked
    stall = _out(x, z, u, NOMINAL, "piston_force")
    ideal = ps * NOMINAL["piston_area_extend"] - pr * NOMINAL["piston_area_retract"]
    # the closed lands still pass clearance and seal leakage, which costs a little pressure
    assert stall == pytest.approx(ideal, rel=1e-2)
    assert stall < ideal
    x, z = _blocked(NOMINAL, -0.38e-3, u)
    assert _out(x, z, u, NOMINAL, "piston_force") == pytest.approx(
        pr * NOMINAL["piston_area_extend"] - ps * NOMINAL["piston_area_retract"], rel=1e-2)


def test_no_load_rate_is_rated_flow_over_piston_area():
    # rated flow Q_r at 35 bar per land (70 bar valve drop) through the opening x; at no load the extension
    # pressures follow from Q1 = A1 v, Q2 = A2 v, p1 A1 = p2 A2: p2 = (pr + alpha^2 ps)/(1 + alpha^3),
    # p1 = alpha p2 (alpha = A2/A1), and v = Q_r sqrt((ps - p1)/35 bar) / A1.
    params = NOMINAL.replace(spool_radial_clearance=0.5e-6, h_leak=1e-6, seal_coulomb_friction=0,
                             seal_friction_pressure_coeff=0, actuator_viscous_friction=0, bench_damping=0,
                             link_damping=0)
    u = MODEL.inputs()
    ps, pr = u[MODEL.input_index("supply_pressure")], u[MODEL.input_index("return_pressure")]
    x0, z0 = MODEL.initial_state(params, u)
    xs = 0.38e-3
    rho = params["oil_density_ref"]
    q_rated = params["valve_discharge_coefficient"] * params["spool_port_width"] * xs * np.sqrt(2 * 35e5 / rho)
    x, z = partial_steady_state(MODEL, params, u, x0, free=["p1", "p2", "v_rod"],
                                equations=["p1", "p2", "v_rod"],
                                fixed_si={"x_spool": xs, "v_spool": 0, "v_cyl": 0, "v_load": 0.1}, z_base=z0)
    # v_load is free-running with the link damping off; the rod must carry no force: check it
    a1, a2 = params["piston_area_extend"], params["piston_area_retract"]
    alpha = a2 / a1
    p2 = (pr + alpha**2 * ps) / (1 + alpha**3)
    p1 = alpha * p2
    v = _out(x, z, u, params, "rod_velocity")
    assert v == pytest.approx(q_rated / a1 * np.sqrt((ps - p1) / 35e5), rel=5e-3)
    assert _out(x, z, u, params, "p1") == pytest.approx(p1, rel=5e-3)
    assert 0.1 < v < 0.2  # the design point of the parameter table: 100-200 mm/s no-load rate


@pytest.mark.parametrize("blockage", [0.0, 0.5])
def test_standby_damping_force_follows_the_orifice_law(blockage):
    # A in by-pass: the contracting chamber c pushes A_c|v| through its damping orifice, the expanding one e
    # refills through orifice + check valve in parallel: p_c = pr + rho/2 (A_c v / (Cd A_d))^2,
    # p_e = pr - rho/2 (A_e v / (Cd (A_d + A_cv)))^2, F = p1 A1 - p2 A2.
    params = NOMINAL.replace(h_leak=1e-6, fault_bypass_blockage=blockage)
    u = MODEL.inputs(mode_solenoid_a=0.0)
    pr = u[MODEL.input_index("return_pressure")]
    x0, z0 = MODEL.initial_state(params, u)
    rho, cd = params["oil_density_ref"], params["damping_orifice_cd"]
    area_d = params["damping_orifice_area"] * (1 - blockage)
    area_e = area_d + params["anti_cavitation_valve_area"]
    areas = np.array([params["piston_area_extend"], params["piston_area_retract"]])
    for v in (-0.06, -0.02, 0.02, 0.06):
        contracting = 0 if v < 0 else 1
        p = np.empty(2)
        q = areas * abs(v)
        p[contracting] = pr + 0.5 * rho * (q[contracting] / (cd * area_d)) ** 2
        p[1 - contracting] = pr - 0.5 * rho * (q[1 - contracting] / (cd * area_e)) ** 2
        force = p[0] * areas[0] - p[1] * areas[1]
        guess = {"p1": 1.2 * p[0], "p2": 1.2 * p[1]}  # start Newton on the high side of both roots
        x, z = partial_steady_state(MODEL, params, u, x0, free=["p1", "p2"], equations=["p1", "p2"],
                                    fixed_si={"v_rod": v, "v_cyl": 0.0, **guess}, z_base=z0)
        assert _out(x, z, u, params, "piston_force") == pytest.approx(force, rel=2e-3)


def test_archard_wear_rate_is_proportional_to_contact_pressure_times_speed():
    u = MODEL.inputs()
    x0, z0 = MODEL.initial_state(NOMINAL, u)
    k_over_h = NOMINAL["archard_wear_coefficient"] / NOMINAL["seal_hardness"]
    iw = MODEL.state_index("seal_wear")
    for v, p1, p2 in ((0.01, 100e5, 100e5), (-0.05, 250e5, 50e5), (0.2, 20e5, 220e5), (0.0, 300e5, 10e5)):
        x = x0.copy()
        for name, value in (("v_rod", v), ("v_cyl", 0.0), ("p1", p1), ("p2", p2)):
            x[MODEL.state_index(name)] = value / MODEL.state_scales[MODEL.state_index(name)]
        rate = float(MODEL.f_ode(x, z0, u, NOMINAL.values)[iw]) * MODEL.state_scales[iw]
        contact = NOMINAL["seal_contact_pressure_preload"] + NOMINAL["seal_pressure_energisation"] * abs(p1 - p2)
        assert rate == pytest.approx(k_over_h * contact * abs(v), rel=1e-9, abs=1e-30)


def test_archard_gap_growth_over_a_stroke_cycle_equals_distance_times_pressure():
    # integrate the model's wear rate along one sine cycle x = X sin(w t) at constant pressures and compare with
    # the slow-time update law: sliding distance 4X at the contact pressure
    from workbench.model.leakage import archard_gap_increment, seal_contact_pressure

    u = MODEL.inputs()
    x0, z0 = MODEL.initial_state(NOMINAL, u)
    amplitude, omega = 0.01, 2 * np.pi
    t = np.linspace(0, 1.0, 4001)
    iw, iv = MODEL.state_index("seal_wear"), MODEL.state_index("v_rod")
    xs = np.tile(x0[:, None], t.size)
    xs[iv] = amplitude * omega * np.cos(omega * t) / MODEL.state_scales[iv]
    f = MODEL.f_ode.map(t.size)
    rates = np.asarray(f(xs, np.tile(z0[:, None], t.size), np.tile(u[:, None], t.size),
                         np.tile(NOMINAL.values[:, None], t.size)))[iw] * MODEL.state_scales[iw]
    growth = np.trapezoid(rates, t)
    dp = float(_out(x0, z0, u, NOMINAL, "delta_p"))
    expected = archard_gap_increment(4 * amplitude, float(seal_contact_pressure(dp, NOMINAL)), NOMINAL)
    assert growth == pytest.approx(expected, rel=1e-4)


def test_bench_restrictor_passes_the_flow_it_was_sized_for():
    from workbench.model.leakage import DETECTION_LEAK_FLOW, DETECTION_PRESSURE_DROP
    from workbench.model.modevalve import restrictor_area_for_flow

    area = restrictor_area_for_flow(DETECTION_LEAK_FLOW, DETECTION_PRESSURE_DROP, NOMINAL)
    u = MODEL.inputs(restrictor_area=area)
    x0, z0 = MODEL.initial_state(NOMINAL, MODEL.inputs())
    x, z = partial_steady_state(MODEL, NOMINAL, u, x0, free=[], equations=[],
                                fixed_si={"p1": 280e5, "p2": 280e5 - DETECTION_PRESSURE_DROP})
    assert _out(x, z, u, NOMINAL, "bypass_flow") == pytest.approx(DETECTION_LEAK_FLOW, rel=1e-9)
