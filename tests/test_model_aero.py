"""Surface and aerodynamics (seed section 3.1): hinge moment from dynamic pressure, hinge-moment coefficients,
angle of attack and gust; the actuators hold it at steady state; the Dryden gust generator has the variance and
correlation time of its spectrum."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.model import ModelConfig, ParameterSet, build_model
from workbench.model.aero import dryden_vertical_gust

MODEL = build_model(ModelConfig(standby=True, load="aero"))
NOMINAL = ParameterSet.nominal()


@pytest.mark.parametrize("q,alpha,gust,command", [(2e4, 0.03, 0.0, 10e-3), (1.2e4, -0.02, 3.0, -20e-3)])
def test_actuators_hold_the_hinge_moment(q, alpha, gust, command):
    v = 180.0
    u = MODEL.inputs(dynamic_pressure=q, true_airspeed=v, angle_of_attack=alpha, gust_velocity=gust,
                     position_command=command)
    x0, z0 = MODEL.initial_state(NOMINAL, u)
    out = MODEL.outputs(x0, z0, u, NOMINAL)
    r = NOMINAL["horn_radius"]
    delta = out["load_position"] / r
    ch = (NOMINAL["hinge_moment_coeff_0"] + NOMINAL["hinge_moment_coeff_alpha"] * (alpha + gust / v)
          + NOMINAL["hinge_moment_coeff_delta"] * delta)
    moment = q * NOMINAL["surface_area"] * NOMINAL["surface_chord"] * ch
    assert out["surface_angle"] == pytest.approx(delta, rel=1e-12)
    assert out["hinge_moment"] == pytest.approx(moment, rel=1e-9)
    assert out["load_force"] == pytest.approx(-moment / r, rel=1e-9)
    # both pistons together balance the aerodynamic force at the horn
    assert out["piston_force"] + out["b_piston_force"] == pytest.approx(-moment / r, abs=1.0)


def test_dryden_gust_has_the_spectrum_variance_and_correlation():
    sigma, v, h, dt = 1.5, 100.0, 300.0, 0.05
    w = dryden_vertical_gust(np.random.default_rng(0), 3000.0, dt, v, h, sigma)
    assert w.std() == pytest.approx(sigma, rel=0.05)
    # autocorrelation of the Dryden vertical spectrum: R(t)/sigma^2 = (1 - t/(2T)) exp(-t/T), T = L/V
    T = h / v
    lag = int(round(T / dt))
    rho = np.mean(w[:-lag] * w[lag:]) / np.mean(w * w)
    assert rho == pytest.approx(0.5 * np.exp(-1.0), abs=0.05)
    same = dryden_vertical_gust(np.random.default_rng(0), 10.0, dt, v, h, sigma)
    np.testing.assert_array_equal(same, dryden_vertical_gust(np.random.default_rng(0), 10.0, dt, v, h, sigma))
