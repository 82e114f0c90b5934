"""Simulated physics: mass conservation in every chamber, and the closed position loop (step and sine).

Each test checks the simulated signals against a law they must obey, not against stored numbers:
- continuity: the flow into a chamber integrates to its volume change plus its oil compression;
- a step command settles inside the controller's dead-band;
- a small sine is tracked with the gain and phase lag of the closed loop linearised about its operating point.
"""

import casadi as ca
import numpy as np
import pytest

from workbench.model.ehsa import default_model
from workbench.simulation.scenarios import Scenario, Segment, builtin_scenario, half_stroke
from workbench.simulation.simulate import simulate


@pytest.fixture(scope="module")
def model():
    return default_model()


@pytest.fixture(scope="module")
def nominal():
    from workbench.model.parameters import ParameterSet

    return ParameterSet.nominal()


def _trapz(y, t):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _chamber_inflow(res, prefix, chamber):
    """Net flow into a chamber through its ports (valve, leak path, Couette, restrictor, stand-by damping),
    i.e. the model's continuity equation without the piston's boundary term (seed Eq. 4)."""
    across = res[prefix + "leak_flow"] + res[prefix + "couette_flow"]  # chamber 1 -> chamber 2
    if prefix + "bypass_flow" in res.outputs:  # the bench restrictor (EHSA A only)
        across = across + res[prefix + "bypass_flow"]
    if chamber == 1:
        return res[prefix + "q1"] - across - res[prefix + "damping_flow_1"]
    return res[prefix + "q2"] + across - res[prefix + "damping_flow_2"]


def test_chamber_flows_integrate_to_volume_change_plus_compression(model, nominal):
    """Oil mass balance per chamber: integral of Q_in dt = Delta V + integral of V/beta(p, T) dp, for both
    chambers of the active unit (restrictor open, so the leakage path carries flow) and of the stand-by unit.
    The quadrature on a 0.05 ms grid is accurate to ~1e-8 of the throughput here; 1e-5 leaves margin and would
    still catch a flow missing from an output (the smallest, the leak, is ~3 % of the throughput)."""
    scen = Scenario("mass", (Segment("sine", 0.2, amplitude=2e-3, frequency=2.0),), restrictor_area=0.2e-6)
    grid = np.linspace(0.0, 0.2, 4001)
    res = simulate(model, nominal, scen, method="idas", rtol=1e-9, grid=grid)
    t = res.time
    assert np.max(np.abs(res["bypass_flow"])) > 1e-6  # the restrictor really carries flow (> 0.06 L/min)
    for prefix in ("", "b_"):
        for chamber in (1, 2):
            q_in = _chamber_inflow(res, prefix, chamber)
            volume = res[f"{prefix}chamber_volume_{chamber}"]
            compliance = volume / res[f"{prefix}bulk_modulus_{chamber}"]
            pressure = res[f"{prefix}p{chamber}"]
            compression = float(np.sum(0.5 * (compliance[1:] + compliance[:-1]) * np.diff(pressure)))
            throughput = _trapz(np.abs(q_in), t)
            assert throughput > 1e-6  # the chamber really exchanged oil
            residual = _trapz(q_in, t) - (volume[-1] - volume[0]) - compression
            assert abs(residual) < 1e-5 * throughput, (prefix, chamber)


def test_step_command_settles_inside_the_dead_band(model, nominal):
    scen = builtin_scenario("step", 1.0, half_stroke=half_stroke(nominal))  # 0.1 s at rest, then 8 mm
    res = simulate(model, nominal, scen, method="idas", rtol=1e-7)
    target = scen.segments[-1].amplitude
    error = res["position_command"] - res["rod_position"]
    band = nominal["controller_deadband"]
    settled = res.time >= 0.6
    assert res["rod_position"][-1] == pytest.approx(target, abs=band)
    assert np.max(np.abs(error[settled])) <= band
    assert np.max(np.abs(res["rod_velocity"][settled])) < 1e-3  # at rest (< 1 mm/s), not passing through


def _linear_frequency_response(model, params, frequency):
    """C (jw I - A)^-1 B + D from position command to rod position, linearised at the resting initial state
    (z eliminated through the model's rootfinder, so the Jacobians include the implicit leakage flows)."""
    u0 = model.inputs()
    x0, _ = model.initial_state(params, u0)
    form = model.ode_form()
    x, pu = form["x"], form["p"]
    n_p = model.p.numel()
    y = model.f_out(x, model.solve_alg_mx(x, pu), pu[n_p:], pu[:n_p])[model.output_names.index("rod_position")]
    k = n_p + model.input_names.index("position_command")
    lin = ca.Function("lin", [x, pu], [ca.jacobian(form["ode"], x), ca.jacobian(form["ode"], pu)[:, k],
                                       ca.jacobian(y, x), ca.jacobian(y, pu)[:, k]])
    A, B, C, D = (np.array(m) for m in lin(x0, np.concatenate([params.values, u0])))
    w = 2 * np.pi * frequency
    return (C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D).item()


def _fit_sine(t, y, frequency):
    """Amplitude and phase (deg) of y by least squares on sin, cos, offset and drift."""
    w = 2 * np.pi * frequency
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t), t])
    a, b, _, _ = np.linalg.lstsq(basis, y, rcond=None)[0]
    return float(np.hypot(a, b)), float(np.degrees(np.arctan2(b, a)))


def test_small_sine_is_tracked_with_the_gain_and_lag_of_the_linearised_loop(model, nominal):
    """0.2 mm at 2 Hz. The valve is made underlapped (10 um, inside the tolerance band) and the dead-band and
    Coulomb frictions are removed so the loop is smooth at null: then the linearisation at rest is the small-
    signal truth. The nominal critically-lapped valve has a flow gain that vanishes at null (it lags ~45 deg
    instead of ~26 deg here), which no linearisation at null represents. The residual non-linearity at this
    amplitude is ~0.02 deg / 0.1 % (measured at 0.5 mm: 0.2 deg, 0.5 %); half a 1 ms sample of delay would be
    0.36 deg, so the 0.3 deg / 0.5 % tolerance detects a time-base or input-interpolation error."""
    params = nominal.replace(spool_underlap=10e-6, controller_deadband=0.0, seal_coulomb_friction=0.0,
                             seal_friction_pressure_coeff=0.0, spool_coulomb_friction=0.0)
    frequency, amplitude, duration = 2.0, 2e-4, 1.5
    scen = Scenario("sine", (Segment("sine", duration, amplitude=amplitude, frequency=frequency),))
    res = simulate(model, params, scen, method="idas", rtol=1e-7)
    last = res.time >= duration - 2 / frequency  # the last two periods, after the start-up transient
    gain, phase = _fit_sine(res.time[last], res["rod_position"][last], frequency)
    g = _linear_frequency_response(model, params, frequency)
    assert -np.degrees(np.angle(g)) > 10  # a real lag to check (~26 deg)
    assert phase == pytest.approx(np.degrees(np.angle(g)), abs=0.3)
    assert gain / amplitude == pytest.approx(abs(g), rel=5e-3)
