"""Fault modes (seed Table 1 and the coil short of Eq. 1): each fault parameter changes the signals it should,
by the amount its severity scale says, at a fixed point of the model; at severity 0 nothing changes."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.model import FAULT_NAMES, ModelConfig, ParameterSet, build_model

MODEL = build_model(ModelConfig(standby=True, load="bench"))
NOMINAL = ParameterSet.nominal()
U = MODEL.inputs(load_force=45e3)
X0, Z0 = MODEL.initial_state(NOMINAL, U)


def _with(x, **si):
    x = x.copy()
    for name, value in si.items():
        k = MODEL.state_index(name)
        x[k] = value / MODEL.state_scales[k]
    return x


def _eval(x, params, z=Z0):
    ode = np.asarray(MODEL.f_ode(x, z, U, params.values)).ravel() * MODEL.state_scales
    return ode, MODEL.outputs(x, z, U, params)


# a point away from equilibrium where every path carries a signal: coil currents, jet pipe deflected, spool
# open, rod moving, unit B in by-pass with chamber 1 pressurised
POINT = _with(X0, i1=6e-3, i2=5e-3, theta_jp=-2e-3, x_spool=0.15e-3, v_rod=0.02, b_p1=60e5, b_v_rod=-0.02)


def _response(params) -> np.ndarray:
    """State derivatives and outputs at POINT with unit B's jet pipe deflected too (its torque motor unpowered:
    the magnetic spring is then the only path of B's magnet), one vector."""
    ode, out = _eval(_with(POINT, b_theta_jp=-1e-3), params)
    return np.concatenate([ode, np.array([out[k] for k in sorted(out)], dtype=float)])


@pytest.mark.parametrize("name", FAULT_NAMES + tuple("b_" + n for n in FAULT_NAMES) + ("h_leak",))
def test_a_fault_grows_continuously_from_the_healthy_unit(name):
    """The healthy unit is every fault at 0 (the seal gap at its new-seal value), and a fault's effect starts
    from there: at small severities e and 2e (1e-4 and 2e-4 of the parameter's range) it changes the state
    derivatives and outputs, and the change at 2e is twice that at e (a smooth fault law has no jump or kink
    at zero severity; a law that ignored its severity, or switched on at a threshold, fails)."""
    spec = NOMINAL.spec(name)
    if name != "h_leak":
        assert NOMINAL[name] == 0.0
    eps = 1e-4 * (spec.upper - spec.lower)
    base = _response(NOMINAL)
    d1 = _response(NOMINAL.replace({name: NOMINAL[name] + eps})) - base
    d2 = _response(NOMINAL.replace({name: NOMINAL[name] + 2 * eps})) - base
    scale = np.abs(base) + 1e-30
    assert np.max(np.abs(d1) / scale) > 1e-9, "the fault changes nothing at this point"
    assert np.linalg.norm(d2 - 2 * d1) <= 0.02 * np.linalg.norm(2 * d1)


def test_feedback_spring_loss_scales_the_spring_torque():
    f = 0.3
    ode0, out0 = _eval(POINT, NOMINAL)
    ode1, out1 = _eval(POINT, NOMINAL.replace(fault_feedback_spring=f))
    k = MODEL.state_index("omega_jp")
    deflection = POINT[MODEL.state_index("x_spool")] * 1e-4 - out0["nozzle_displacement"]
    spring_torque = NOMINAL["jet_pipe_length"] * NOMINAL["feedback_spring_stiffness"] * deflection
    assert ode1[k] - ode0[k] == pytest.approx(-f * spring_torque / NOMINAL["jet_pipe_inertia"], rel=1e-9)
    assert ode1[MODEL.state_index("v_spool")] != ode0[MODEL.state_index("v_spool")]
    assert out1["rod_lvdt_v1"] == out0["rod_lvdt_v1"]  # nothing outside the servo-valve


def test_feedback_spring_loss_raises_spool_travel_per_current_at_steady_state():
    # Table 1 feature x_sv/i_sv: with the loop closed, the steady spool opening needed for a leak is the same,
    # so the current that holds it drops as the spring weakens (x_s ~ -Tm/(l k_fb))
    params = NOMINAL.replace(h_leak=25e-6)
    x_h, z_h = MODEL.initial_state(params, U)
    x_f, z_f = MODEL.initial_state(params.replace(fault_feedback_spring=0.4), U)
    healthy, faulty = MODEL.outputs(x_h, z_h, U, params), MODEL.outputs(x_f, z_f, U, params)
    ratio_h = healthy["spool_position"] / healthy["coil_current_1"]
    ratio_f = faulty["spool_position"] / faulty["coil_current_1"]
    assert ratio_f / ratio_h == pytest.approx(1 / 0.6, rel=0.1)


def test_magnet_loss_scales_the_torque_at_the_neutral_armature():
    point = _with(POINT, theta_jp=0.0)
    _, out0 = _eval(point, NOMINAL)
    _, out1 = _eval(point, NOMINAL.replace(fault_magnet=0.25))
    # at theta = 0, T = 4 a Phi N i / g ... linear in the polarising flux
    assert out1["torque_motor_torque"] == pytest.approx(0.75 * out0["torque_motor_torque"], rel=1e-12)


def test_jet_pipe_distortion_offsets_the_nozzle_and_needs_a_holding_current():
    d = 10e-6
    _, out0 = _eval(POINT, NOMINAL)
    _, out1 = _eval(POINT, NOMINAL.replace(fault_jet_pipe_distortion=d))
    assert out1["nozzle_displacement"] - out0["nozzle_displacement"] == pytest.approx(d, rel=1e-9)
    x1, z1 = MODEL.initial_state(NOMINAL.replace(fault_jet_pipe_distortion=d), U)
    held = MODEL.outputs(x1, z1, U, NOMINAL)
    healthy = MODEL.outputs(X0, Z0, U, NOMINAL)
    # Table 1 feature |i|/i_max: a null bias current appears (tens of uA against ~0 when healthy)
    assert abs(held["coil_current_1"] - healthy["coil_current_1"]) > 1e-4


def test_jet_pipe_blockage_scales_the_recovered_pressure():
    point = _with(POINT, v_spool=0.0)
    _, out0 = _eval(point, NOMINAL)
    _, out1 = _eval(point, NOMINAL.replace(fault_jet_pipe_blockage=0.4))
    assert out1["control_pressure_difference"] == pytest.approx(0.6 * out0["control_pressure_difference"],
                                                                rel=1e-12)


def test_lvdt_short_lowers_secondary_one_and_breaks_the_sum_monitor():
    _, out0 = _eval(POINT, NOMINAL)
    _, out1 = _eval(POINT, NOMINAL.replace(fault_lvdt_short=0.2))
    assert out1["rod_lvdt_v1"] == pytest.approx(0.8 * out0["rod_lvdt_v1"], rel=1e-12)
    assert out1["rod_lvdt_v2"] == out0["rod_lvdt_v2"]
    assert out0["rod_lvdt_v1"] + out0["rod_lvdt_v2"] == pytest.approx(NOMINAL["lvdt_sum_voltage"], rel=1e-12)
    assert out1["rod_position"] != pytest.approx(out0["rod_position"])  # the loop closes on a biased reading


@pytest.mark.parametrize(("lvdt", "position", "zero", "full_scale"), [
    ("spool_lvdt", "spool_position", 0.0, "spool_stroke"),
    ("mode_lvdt", "mode_valve_position", 0.5, "mode_valve_stroke"),
])
def test_spool_and_mode_valve_lvdts_read_their_spools_and_show_the_winding_short(lvdt, position, zero,
                                                                                 full_scale):
    vsum, fs = NOMINAL["lvdt_sum_voltage"], NOMINAL[full_scale]
    point = _with(POINT, x_mode=0.8 * NOMINAL["mode_valve_stroke"], b_x_mode=0.1 * NOMINAL["mode_valve_stroke"],
                  b_x_spool=-0.1e-3)
    _, out0 = _eval(point, NOMINAL)
    for unit in ("", "b_"):
        v1, v2 = out0[f"{unit}{lvdt}_v1"], out0[f"{unit}{lvdt}_v2"]
        x = out0[unit + position] - zero * NOMINAL["mode_valve_stroke"]
        assert abs(x) > 0.05 * fs  # a reading away from the electrical zero
        assert v1 + v2 == pytest.approx(vsum, rel=1e-12)  # the sum monitor holds when healthy
        assert fs * (v1 - v2) / (v1 + v2) == pytest.approx(x, rel=1e-12)  # the ratiometric reading
        assert v1 == pytest.approx(0.5 * vsum * (1 + x / fs), rel=1e-12)
    for unit, other in (("", "b_"), ("b_", "")):
        _, out1 = _eval(point, NOMINAL.replace({unit + "fault_lvdt_short": 0.3}))
        assert out1[f"{unit}{lvdt}_v1"] == pytest.approx(0.7 * out0[f"{unit}{lvdt}_v1"], rel=1e-12)
        assert out1[f"{unit}{lvdt}_v2"] == out0[f"{unit}{lvdt}_v2"]
        assert out1[f"{unit}{lvdt}_v1"] + out1[f"{unit}{lvdt}_v2"] < 0.95 * vsum  # the monitor trips
        assert out1[f"{other}{lvdt}_v1"] == out0[f"{other}{lvdt}_v1"]  # the other unit's LVDT is untouched


def test_winding_short_raises_coil_one_current_by_one_over_one_minus_ws():
    ws = 0.3
    params = NOMINAL.replace(fault_winding_short=ws, h_leak=25e-6)
    x, z = MODEL.initial_state(params, U)
    out = MODEL.outputs(x, z, U, params)
    # same supply voltage VS on both coils (Eq. 1): i1 = VS / (Rs (1 - Ws)), i2 = VS / Rs
    assert out["coil_current_1"] == pytest.approx(out["coil_current_2"] / (1 - ws), rel=1e-6)
    assert abs(out["coil_current_2"]) > 1e-5


@pytest.mark.parametrize("prefix", ["", "b_"])
def test_bypass_blockage_reduces_the_damping_orifice_of_its_own_unit(prefix):
    # unit B is in by-pass at POINT with chamber 1 at 60 bar: its orifice flow scales with the open area
    f = 0.5
    _, out0 = _eval(POINT, NOMINAL)
    _, out1 = _eval(POINT, NOMINAL.replace({prefix + "fault_bypass_blockage": f}))
    if prefix == "b_":
        assert out1["b_damping_flow_1"] == pytest.approx((1 - f) * out0["b_damping_flow_1"], rel=1e-9)
    else:  # unit A is active: its by-pass is closed (residual opening 2e-9), so its blockage changes ~nothing
        assert abs(out0["damping_flow_1"]) < 1e-10 and abs(out1["damping_flow_1"]) < 1e-10
        assert out1["p1"] == out0["p1"] and out1["b_damping_flow_1"] == out0["b_damping_flow_1"]


def test_internal_leakage_gap_raises_the_leak_flow():
    _, out0 = _eval(POINT, NOMINAL)
    _, out1 = _eval(POINT, NOMINAL.replace(h_leak=2 * NOMINAL["h_leak"]))
    assert out1["couette_flow"] == pytest.approx(2 * out0["couette_flow"], rel=1e-12)
    x1, z1 = MODEL.initial_state(NOMINAL.replace(h_leak=23e-6), U)
    worn = MODEL.outputs(x1, z1, U, NOMINAL)
    healthy = MODEL.outputs(X0, Z0, U, NOMINAL)
    # Table 1 feature x_sv / delta_p: a larger spool opening for the same load
    assert abs(worn["leak_flow"]) > 20 * abs(healthy["leak_flow"])
    assert abs(worn["spool_position"]) > 5 * abs(healthy["spool_position"])
