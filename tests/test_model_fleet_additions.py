"""Model additions of the fleet issue against hand physics: the airframe attachment input z(t) of Eq. 4 and its
vibration spectrum, the supply-line check valve, the geometry consistency checks."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from bench_data.errors import BadInputError
from workbench.model import ModelConfig, ParameterSet, build_model, servovalve
from workbench.model.airframe import G0, attachment_vibration, displacement_variance
from workbench.model.consistency import geometry_problems, require_consistent
from workbench.simulation import InputSignals, simulate

NOMINAL = ParameterSet.nominal()


# --- z(t): Eq. 4 ---------------------------------------------------------------------------------------------

def test_attachment_input_enters_eq4_as_spring_and_damper():
    """d(v_cyl')/dz = k_s / m_c and d(v_cyl')/dz' = c_s / m_c (Eq. 4: ... + k_s (z - y) + c_s (z' - y'))."""
    model = build_model(ModelConfig(standby=False, load="bench"))
    k = model.state_index("v_cyl")
    u_z, u_v = model.input_index("attachment_displacement"), model.input_index("attachment_velocity")
    jac = ca.Function("j", [model.x, model.z, model.u, model.p], [ca.jacobian(model.ode[k], model.u)])
    x0, z0 = model.initial_state(NOMINAL, model.inputs())
    J = np.asarray(jac(x0, z0, model.inputs(), NOMINAL.values)) * model.state_scales[k]  # SI derivative
    assert J[0, u_z] == pytest.approx(NOMINAL["attachment_stiffness"] / NOMINAL["cylinder_mass"], rel=1e-12)
    assert J[0, u_v] == pytest.approx(NOMINAL["attachment_damping"] / NOMINAL["cylinder_mass"], rel=1e-12)


def test_static_attachment_offset_moves_cylinder_and_rod_together():
    """A held airframe offset z0 with a bench load F: the cylinder sits at z0 - F_piston/k_s and the rod LVDT
    (rod relative to cylinder) still reads the command: the loop closes on the relative position."""
    model = build_model(ModelConfig(standby=False, load="bench"))
    z0, load, cmd = 0.4e-3, 30e3, 2e-3
    u = model.inputs(attachment_displacement=z0, load_force=load, position_command=cmd)
    x, z = model.initial_state(NOMINAL, u)
    out = model.outputs(x, z, u, NOMINAL)
    y = model.to_si(x)[model.state_index("y_cyl")]
    # statics: the cylinder spring carries the piston's net force (friction 0 at rest, no end stop)
    assert y == pytest.approx(z0 - out["piston_force"] / NOMINAL["attachment_stiffness"], rel=1e-6)
    assert out["piston_force"] == pytest.approx(load, rel=1e-4)
    assert abs(out["rod_position"] - cmd) <= NOMINAL["controller_deadband"]


def test_vibration_spectrum_variance_by_hand():
    psd, f1, f2 = 1e-4, 10.0, 60.0
    by_hand = psd * G0**2 / (2 * math.pi) ** 4 * (f1**-3 - f2**-3) / 3
    assert displacement_variance(psd, f1, f2) == pytest.approx(by_hand)
    vib = attachment_vibration(np.random.default_rng(3), psd, f1, f2, lines=32)
    assert vib.variance == pytest.approx(by_hand, rel=1e-12)  # line powers are the exact band integrals
    t = np.arange(0.0, 40.0, 1e-3)
    zt = vib.displacement(t)
    assert np.var(zt) == pytest.approx(by_hand, rel=0.15)  # a 40 s record of 32 random-phase lines
    # z' is the derivative of z (central difference, 1 us)
    tt = np.linspace(0.0, 1.0, 11)
    fd = (vib.displacement(tt + 1e-6) - vib.displacement(tt - 1e-6)) / 2e-6
    np.testing.assert_allclose(vib.velocity(tt), fd, rtol=1e-5, atol=1e-9)


# --- the supply check valve ------------------------------------------------------------------------------------

def _metering(x_spool, p1, p2, ps=346e5, pr=5e5):
    rho, nu = 845.0, 14.3e-6
    q1, q2, _ = servovalve.metering_flows(x_spool, ps, pr, p1, p2, rho, nu, NOMINAL, check_valve=True)
    return float(q1), float(q2)


def test_check_valve_blocks_backflow_into_supply():
    x = 0.2e-3  # P->1 and 2->R open
    # chamber 1 below supply: the land follows the orifice law of its own (turbulent at this drop)
    q_fwd, _ = _metering(x, 300e5, 100e5)
    w, cd = NOMINAL["spool_port_width"], NOMINAL["valve_discharge_coefficient"]
    area = w * math.sqrt((x + NOMINAL["spool_underlap"]) ** 2 + NOMINAL["spool_radial_clearance"] ** 2)
    by_hand = cd * area * math.sqrt(2 * (346e5 - 300e5) / 845.0)
    # minus the closed 1->R land's radial-clearance leak and the laminar correction of Cd (a few per cent)
    assert q_fwd == pytest.approx(by_hand, rel=0.05)
    # chamber 1 pushed 20 bar above supply (load above stall): without the check valve the open land would pass
    # a reverse flow of the same law, ~ cd*area*sqrt(2*20 bar/rho); with it the P land passes nothing and the
    # port's net flow is only the closed 1->R land's clearance leak (the land function, by hand)
    q_back, _ = _metering(x, 366e5, 100e5)
    reverse = cd * area * math.sqrt(2 * 20e5 / 845.0)
    q_1r, _ = servovalve.land(NOMINAL["spool_underlap"] - x, 366e5 - 5e5, 845.0, 14.3e-6, NOMINAL)
    assert q_back == pytest.approx(-float(q_1r), rel=1e-6, abs=1e-4 * reverse)
    # without the check valve (the model's default structure) the open land does return that flow
    rho, nu = 845.0, 14.3e-6
    q_open, _, _ = servovalve.metering_flows(x, 346e5, 5e5, 366e5, 100e5, rho, nu, NOMINAL)
    assert float(q_open) + float(q_1r) == pytest.approx(-reverse, rel=0.05)


def test_load_above_stall_holds_the_chamber_above_supply():
    """A bench load of 1.3 x stall pushes the rod in: chamber 1 rises above supply and holds (no flow into
    the supply line); the rod only creeps back by the leakage."""
    model = build_model(ModelConfig(standby=False, load="bench", supply_check_valve=True))
    ps = NOMINAL.spec("piston_area_extend").value * 345e5
    t = np.linspace(0.0, 1.5, 3001)
    load = np.interp(t, [0.0, 0.2, 0.5, 1.5], [0.0, 0.0, 1.3 * ps, 1.3 * ps])
    res = simulate(model, NOMINAL, InputSignals(t, {"load_force": load, "position_command": 5e-3}), rtol=1e-6)
    late = res.time > 0.8
    supply = res["supply_pressure"][0]
    assert np.max(res["p1"][late]) > supply + 20e5
    # the port's net flow is the closed 1->R land's clearance leak alone: the P land passes nothing backwards
    k = -1
    q_1r, _ = servovalve.land(NOMINAL["spool_underlap"] - res["spool_position"][k],
                              res["p1"][k] - res["return_pressure"][k], float(res["oil_density"][k]),
                              float(res["oil_viscosity"][k]), NOMINAL)
    assert res["q1"][k] == pytest.approx(-float(q_1r), rel=1e-3)
    assert res["q1"][k] > -1e-5  # < 0.6 L/min, where an open land would return litres per minute
    # the rod creeps back only as fast as chamber 1 loses oil (continuity at steady pressure): the clearance leak
    # and the piston-seal leak, v = (q1 - Q_leak) / A1, about 1.5 mm/s instead of a land's litres per minute
    creep = (res["q1"][k] - res["leak_flow"][k]) / NOMINAL["piston_area_extend"]
    assert np.mean(res["rod_velocity"][res.time > 1.2]) == pytest.approx(creep, rel=0.1)
    assert -3e-3 < creep < 0.0


# --- geometry --------------------------------------------------------------------------------------------------

def test_nominal_geometry_is_consistent_and_the_old_spool_was_not():
    assert geometry_problems(NOMINAL) == []
    # the former table: a spool whose diameter followed from its end area (3.5 mm) could not carry 11.8 mm ports
    old = NOMINAL.replace(spool_diameter=math.sqrt(4 * NOMINAL["spool_end_area"] / math.pi))
    with pytest.raises(BadInputError, match=r"^p: impossible geometry: spool_port_width 11.8 mm exceeds the "
                                            r"circumference 11 mm of the 3.5 mm spool \(spool_diameter\)$"):
        require_consistent(old, "p")
    fat_ends = NOMINAL.replace(spool_diameter=3.4e-3, spool_port_width=10e-3)
    assert geometry_problems(fat_ends) == [
        "spool_end_area 9.6 mm^2 exceeds the cross-section 9.08 mm^2 of the 3.4 mm spool (spool_diameter)"]


def test_geometry_checks_refuse_each_impossible_part():
    bad = NOMINAL.replace(piston_area_retract=46e-4)
    assert geometry_problems(bad) == ["piston_area_retract must be below piston_area_extend (the rod has an area)"]
    wide = NOMINAL.replace(leak_width=0.30)
    assert geometry_problems(wide)[0].startswith("leak_width 300 mm exceeds the circumference 237.8 mm")
    gap = NOMINAL.replace(h_leak=80e-6, piston_area_extend=30e-4, piston_area_retract=25e-4, leak_width=0.19)
    assert geometry_problems(gap) == []  # 80 um in a 61.8 mm bore is still below D/100
    assert geometry_problems({**NOMINAL.as_dict(), "h_leak": 0.8e-3}) == [
        "h_leak 800 um is not a seal gap for a 75.7 mm bore"]
