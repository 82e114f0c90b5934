"""Internal leakage (seed Eqs. 5-7): the model's algebraic leakage flow against an independent brentq solution
of Eq. 5, its laminar limit against the slot-flow formula, the Couette term, and the flow <-> gap helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from workbench.model import ModelConfig, ParameterSet, build_model
from workbench.model.leakage import (
    DETECTION_LEAK_FLOW,
    DETECTION_PRESSURE_DROP,
    LPM,
    gap_for_leak_flow,
    leak_flow,
    slot_flow,
)
from workbench.model.statics import partial_steady_state

MODEL = build_model(ModelConfig(standby=False))
NOMINAL = ParameterSet.nominal()


def oil_properties(temperature: float) -> tuple[float, float]:
    """(dynamic viscosity [Pa s], density [kg/m^3]) of the MIL-PRF-83282 oil at `temperature` [K], written here
    independently of `workbench.model.fluid`: ASTM D341 (Walther) through the catalogue points 14.3 cSt at
    40 degC and 3.57 cSt at 100 degC, density 845 kg/m^3 at 40 degC with 7e-4 /K volumetric expansion (the
    typical data-sheet values the parameter table cites; tests/test_oracle_constitutive.py checks them against
    the specification)."""
    w40, w100 = (math.log10(math.log10(nu + 0.7)) for nu in (14.3, 3.57))
    slope = (w40 - w100) / (math.log10(373.15) - math.log10(313.15))
    nu_cst = 10 ** (10 ** (w40 - slope * (math.log10(temperature) - math.log10(313.15)))) - 0.7
    rho = 845.0 * (1.0 - 7.0e-4 * (temperature - 313.15))
    return nu_cst * 1e-6 * rho, rho


def eq5_reference(h: float, dp: float, params, temperature: float) -> float:
    """Eq. 5 exactly as printed, solved by brentq: dp = Rl Q + (Rt1 + Rt2) Q|Q|, Cd = 0.22 sqrt(ln(1 + Re))
    held at its Re = 5000 value above (the validity limit the seed quotes), Re = rho (Q/(w h)) (2h) / mu; the
    oil's viscosity and density from `oil_properties`, not from the code under test."""
    mu, rho = oil_properties(temperature)
    w, L, kc = params["leak_width"], params["leak_length"], params["leak_conformity"]
    rl = 12 * mu * L / (kc * w * h**3) + params["seal_permeability_resistance"]

    def residual(q):
        re = min(2 * rho * abs(q) / (mu * w), 5000.0)
        cd = 0.22 * math.sqrt(math.log1p(re))
        rt = rho / (2 * (cd * w * h) ** 2)
        return rl * q + 2 * rt * q * abs(q) - dp

    bound = abs(dp) / rl  # laminar-only flow: the turbulent terms can only lower |Q|
    return brentq(residual, -bound * (1 + 1e-12), bound * (1 + 1e-12), xtol=1e-16, rtol=1e-13)


def model_leak_flow(params, p1: float, p2: float, temperature: float) -> float:
    """The leakage flow the assembled DAE's algebraic equation gives at chamber pressures p1, p2."""
    u = MODEL.inputs(oil_temperature=temperature)
    x0, z0 = MODEL.initial_state(NOMINAL, MODEL.inputs())
    x, z = partial_steady_state(MODEL, params, u, x0, free=[], equations=[],
                                fixed_si={"p1": p1, "p2": p2, "v_rod": 0.0, "v_cyl": 0.0})
    return MODEL.outputs(x, z, u, params)["leak_flow"]


@pytest.mark.parametrize("h", [3e-6, 7.2e-6, 15e-6, 30e-6, 60e-6])
@pytest.mark.parametrize("dp", [-50e5, 10e5, 100e5, 270e5])
def test_model_leakage_matches_a_direct_solution_of_eq5(h, dp):
    params = NOMINAL.replace(h_leak=h)
    q_ref = eq5_reference(h, dp, params, 313.15)
    assert model_leak_flow(params, 150e5 + dp / 2, 150e5 - dp / 2, 313.15) == pytest.approx(q_ref, rel=1e-5)
    assert leak_flow(h, dp, params) == pytest.approx(q_ref, rel=1e-5)


@pytest.mark.parametrize("temperature", [263.15, 313.15, 363.15])
def test_leakage_depends_on_temperature_through_viscosity(temperature):
    params = NOMINAL.replace(h_leak=20e-6)
    q_ref = eq5_reference(20e-6, 270e5, params, temperature)
    assert model_leak_flow(params, 280e5, 10e5, temperature) == pytest.approx(q_ref, rel=1e-5)


def test_laminar_limit_is_the_slot_flow_formula():
    # with Rp = 0, as Q -> 0 Cd^2 ~ Re ~ Q, so the turbulent terms tend to mu Q / (2 * 0.22^2 w h^2): a fixed
    # fraction kc h / (0.1936 * 6 L) of the laminar resistance, negligible for thin gaps
    params = NOMINAL.replace(seal_permeability_resistance=0.0)
    for h in (3e-6, 7.2e-6):
        correction = params["leak_conformity"] * h / (2 * 0.22**2 * 12 * params["leak_length"])
        for dp in (1e3, 1e5):
            ratio = leak_flow(h, dp, params) / slot_flow(h, dp, params)
            assert ratio == pytest.approx(1 / (1 + correction), rel=1e-3)
            assert abs(ratio - 1) < 2e-3
    # a worn seal at 270 bar is far from laminar: the turbulent inlet/outlet losses matter
    assert leak_flow(60e-6, 270e5, params) < 0.9 * slot_flow(60e-6, 270e5, params)


def test_leakage_is_odd_and_smooth_through_zero():
    params = NOMINAL.replace(h_leak=20e-6)
    q = [leak_flow(20e-6, dp, params) for dp in (-1.0, 0.0, 1.0)]
    assert q[1] == pytest.approx(0.0, abs=1e-18)
    assert q[0] == pytest.approx(-q[2], rel=1e-9)
    assert q[2] > 0


def test_couette_flow_is_eq7():
    u = MODEL.inputs()
    x0, z0 = MODEL.initial_state(NOMINAL, u)
    x = x0.copy()
    x[MODEL.state_index("v_rod")] = 0.05 / MODEL.state_scales[MODEL.state_index("v_rod")]
    out = MODEL.outputs(x, z0, u, NOMINAL)
    expected = 0.5 * NOMINAL["leak_conformity"] * NOMINAL["leak_width"] * NOMINAL["h_leak"] * 0.05
    assert out["couette_flow"] == pytest.approx(expected, rel=1e-12)


def test_gap_helpers_invert_each_other_at_the_seed_detection_level():
    h = gap_for_leak_flow(DETECTION_LEAK_FLOW, NOMINAL)
    assert leak_flow(h, DETECTION_PRESSURE_DROP, NOMINAL) == pytest.approx(DETECTION_LEAK_FLOW, rel=1e-9)
    assert eq5_reference(h, DETECTION_PRESSURE_DROP, NOMINAL, 313.15) == pytest.approx(DETECTION_LEAK_FLOW,
                                                                                        rel=1e-5)
    healthy = leak_flow(NOMINAL["h_leak"], 270e5, NOMINAL) / LPM
    assert 0.05 < healthy < 0.2  # the table's nominal seal is a healthy one (0.05-0.2 L/min class)
    assert h > NOMINAL["h_leak"]
    assert np.isfinite(h)
