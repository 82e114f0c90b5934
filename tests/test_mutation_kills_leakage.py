"""Hand-computed cases for the seal-wear and leakage-vocabulary functions of workbench/model/leakage.py that the
mutation selection reached only through model builds or CLI tests (issue 23, item 3).

Archard's law, the pressure-energised contact pressure and the slot flow are evaluated by hand from their
stated formulas with the parameter table's values; the leakage record's echo and its unit conversions are
checked against hand-written strings; the gap helper's range error is matched in full.
"""

from __future__ import annotations

import math

import pytest

from bench_data.errors import BadInputError
from tests.test_oracle_constitutive import _walther_nu_cst
from workbench.model import leakage
from workbench.model.parameters import ParameterSet

NOMINAL = ParameterSet.nominal()
def oil_properties(temperature: float) -> tuple[float, float]:
    """(mu [Pa s], rho [kg/m^3]) by ASTM D341 through 14.3 cSt at 40 degC and 3.57 cSt at 100 degC and 845 kg/m^3
    at 40 degC with 7e-4 /K expansion, written outside `fluid` (the oracle of tests/test_oracle_constitutive.py;
    test_model_leakage.py has the same one but builds a model on import)."""
    nu = _walther_nu_cst(temperature, ((313.15, 14.3), (373.15, 3.57))) * 1e-6
    rho = 845.0 * (1.0 - 7.0e-4 * (temperature - 313.15))
    return nu * rho, rho


K_WEAR, HARDNESS = 1.7e-9, 3.0e7  # archard_wear_coefficient (-), seal_hardness (Pa): parameter table
PC0, KAPPA = 5.0e6, 0.5  # seal_contact_pressure_preload (Pa), seal_pressure_energisation (-)


def test_contact_pressure_is_the_preload_plus_the_energised_share_of_the_drop():
    """p_c = p_c0 + kappa |dp|, |dp| smoothed as dp tanh(dp / 0.1 bar): 50 bar either way -> 5 MPa + 2.5 MPa;
    at 0.05 bar the smoothing reads 5e3 tanh(0.5) Pa; exactly the preload at dp = 0."""
    assert float(leakage.seal_contact_pressure(50e5, NOMINAL)) == pytest.approx(PC0 + KAPPA * 50e5, rel=1e-12)
    assert float(leakage.seal_contact_pressure(-50e5, NOMINAL)) == pytest.approx(PC0 + KAPPA * 50e5, rel=1e-12)
    assert float(leakage.seal_contact_pressure(5e3, NOMINAL)) == pytest.approx(
        PC0 + KAPPA * 5e3 * math.tanh(0.5), rel=1e-12)
    assert float(leakage.seal_contact_pressure(0.0, NOMINAL)) == PC0


def test_archard_rate_and_gap_increment_by_hand():
    """dh/dt = (k / H) p_c |v|: at 100 bar and 20 mm/s, (1.7e-9 / 3e7) * 10 MPa * 0.02 m/s = 1.133e-11 m/s,
    the same in either direction of sliding, with |v| smoothed as v tanh(v / 0.1 mm/s) (5e-5 m/s: tanh 0.5);
    the slow-time increment over 1 km of travel at 10 MPa is (k / H) p_c s = 0.567 um."""
    pc = PC0 + KAPPA * 100e5
    rate = K_WEAR / HARDNESS * pc * 0.02
    assert float(leakage.archard_rate(100e5, 0.02, NOMINAL)) == pytest.approx(rate, rel=1e-12)
    assert float(leakage.archard_rate(100e5, -0.02, NOMINAL)) == pytest.approx(rate, rel=1e-12)
    assert float(leakage.archard_rate(100e5, 5e-5, NOMINAL)) == pytest.approx(
        K_WEAR / HARDNESS * pc * 5e-5 * math.tanh(0.5), rel=1e-12)
    assert float(leakage.archard_rate(100e5, 0.0, NOMINAL)) == 0.0
    assert leakage.archard_gap_increment(1000.0, 10e6, NOMINAL) == pytest.approx(K_WEAR / HARDNESS * 10e6 * 1e3,
                                                                                 rel=1e-12)


@pytest.mark.parametrize("temperature", [293.15, 313.15, 353.15])
def test_slot_flow_is_the_plane_poiseuille_law(temperature):
    """Q = kc w h^3 dp / (12 mu L) (kc 0.6, w 0.238 m, L 6 mm) with mu from the ASTM D341 evaluation above
    (independent of `fluid`): 10 um at 100 bar."""
    mu, _ = oil_properties(temperature)
    expected = 0.6 * 0.238 * (10e-6) ** 3 * 100e5 / (12.0 * mu * 6e-3)
    assert leakage.slot_flow(10e-6, 100e5, NOMINAL, temperature) == pytest.approx(expected, rel=1e-9)


def test_the_laminar_guess_bounds_the_flow_and_the_residual_vanishes_at_it_for_rl_only():
    """dp / Rl with Rl = 12 mu L / (kc w h^3) + Rp (Rp 5e10 Pa s/m^3): the laminar-only flow, above the Eq. 5
    flow (the turbulent terms only lower it); the scaled residual at the Eq. 5 flow is 0."""
    h, dp, T = 20e-6, 270e5, 313.15
    mu, _ = oil_properties(T)
    rl = 12.0 * mu * 6e-3 / (0.6 * 0.238 * h**3) + 5e10
    guess = float(leakage.laminar_guess(dp, h, T, NOMINAL))
    assert guess == pytest.approx(dp / rl, rel=1e-9)
    q = leakage.leak_flow(h, dp, NOMINAL, T)
    assert 0 < q < guess
    assert abs(float(leakage.leak_residual(q, dp, h, T, NOMINAL, 1e-5))) < 1e-6


def test_the_leakage_record_in_engineering_units_and_its_two_echo_lines():
    """to_dict: um, L/min, bar, degC with the unit in the key; describe() puts the spelling the user gave first."""
    level = leakage.LeakageLevel(gap=23.4e-6, flow=3.03 / 60000.0, reference_pressure=270e5, temperature=313.15,
                                 given="flow")
    d = level.to_dict()
    assert set(d) == {"seal_gap_um", "flow_L_min", "reference_pressure_bar", "oil_temperature_degC", "given"}
    assert d["seal_gap_um"] == pytest.approx(23.4, rel=1e-12)
    assert d["flow_L_min"] == pytest.approx(3.03, rel=1e-12)
    assert d["reference_pressure_bar"] == pytest.approx(270.0, rel=1e-12)
    assert d["oil_temperature_degC"] == pytest.approx(40.0, abs=1e-12)
    assert d["given"] == "flow"
    assert level.describe() == "leakage 3.03 L/min at 270 bar = seal gap 23.4 um at 40 °C"
    as_gap = leakage.LeakageLevel(23.4e-6, 3.03 / 60000.0, 270e5, 353.15, "gap")
    assert as_gap.describe() == "leakage seal gap 23.4 um = 3.03 L/min at 270 bar at 80 °C"


def test_zero_levels_and_the_gap_helpers_range():
    """A zero gap or a zero flow is no leakage in both spellings (no solve); a flow no gap of 0.1 um - 1 mm
    passes is refused, naming the flow and the range."""
    none_gap = leakage.parse_leakage("0 um", NOMINAL)
    assert (none_gap.gap, none_gap.flow, none_gap.given) == (0.0, 0.0, "gap")
    none_flow = leakage.parse_leakage("0 L/min", NOMINAL)
    assert (none_flow.gap, none_flow.flow, none_flow.given) == (0.0, 0.0, "flow")
    assert none_flow.reference_pressure == 270e5 and none_flow.temperature == 313.15
    with pytest.raises(BadInputError) as err:
        leakage.gap_for_leak_flow(1.0, NOMINAL)
    assert str(err.value) == "leak flow: 1 m^3/s at 2.7e+07 Pa is outside the gaps 1e-07-0.001 m"
    # a bare number is a gap in metres
    assert leakage.parse_leakage(20e-6, NOMINAL).gap == 20e-6
    assert leakage.parse_leakage("20e-6", NOMINAL).given == "gap"


def test_couette_flow_is_eq7_by_hand():
    """Q_C = (kc / 2) w h (x' - y') (kc 0.6, w 0.238 m): 20 um at 0.05 m/s, both directions (mutmut saw no test:
    test_model_leakage's Eq. 7 check goes through a model built at import)."""
    assert float(leakage.couette_flow(20e-6, 0.05, NOMINAL)) == pytest.approx(0.5 * 0.6 * 0.238 * 20e-6 * 0.05,
                                                                             rel=1e-12)
    assert float(leakage.couette_flow(20e-6, -0.05, NOMINAL)) == pytest.approx(-0.5 * 0.6 * 0.238 * 20e-6 * 0.05,
                                                                              rel=1e-12)
