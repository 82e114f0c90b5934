"""Input signals and scenarios: the command profiles, the bench sequence and the scenario-file schema."""

import textwrap
from pathlib import Path

import numpy as np
import pytest

from bench_data.errors import BadInputError
from workbench.simulation.inputs import DEFAULT_INPUTS, InputSignals, default_input, smooth_step
from workbench.simulation.scenarios import builtin_scenario, load_scenario_file, resolve_scenario


def test_unset_inputs_take_the_bench_defaults_and_unknown_inputs_are_refused():
    sig = InputSignals.constant(1.0, position_command=0.002)
    names = ("position_command", "supply_pressure", "oil_temperature", "mode_solenoid_a", "mode_solenoid_b")
    cmd, supply, oil, sol_a, sol_b = sig.matrix(names)[:, 0]
    assert cmd == 0.002
    assert supply == pytest.approx(345e5 + 101325.0)  # 5000 psi gauge, stored absolute
    assert oil == pytest.approx(313.15)  # 40 degC
    assert (sol_a, sol_b) == (1.0, 0.0)  # EHSA A active, EHSA B in stand-by
    with pytest.raises(BadInputError) as err:
        sig.matrix(("supply_pressure",))
    assert str(err.value) == "input position_command: the model has no such input (has: supply_pressure)"
    assert default_input("load_force") == DEFAULT_INPUTS["load_force"] == 0.0


def test_inputs_pass_through_their_knots_reproduce_lines_and_are_held_outside():
    t = np.linspace(0.0, 3.0, 31)
    sig = InputSignals(t, {"load_force": 5.0 + 2.0 * t, "supply_pressure": np.sin(t) * 1e5 + 3e7})
    names = ("load_force", "supply_pressure", "oil_temperature")
    at_knots = sig.sample(t, names)
    np.testing.assert_allclose(at_knots[0], 5.0 + 2.0 * t, rtol=1e-12)
    np.testing.assert_allclose(at_knots[1], np.sin(t) * 1e5 + 3e7, rtol=1e-12)
    between = sig.sample(np.array([-1.0, 0.05, 1.234, 4.0]), names)
    np.testing.assert_allclose(between[0], [5.0, 5.1, 5.0 + 2.468, 11.0], rtol=1e-12)  # a line stays a line
    # a cubic spline of a smooth signal on 0.1 s knots: error ~ h^4 max|4th derivative| / 384 = 3e-7 x amplitude
    np.testing.assert_allclose(between[1][1:3], np.sin([0.05, 1.234]) * 1e5 + 3e7, atol=0.1)
    assert np.all(between[2] == 313.15)  # unset: the default, constant


def test_smooth_step_is_monotone_reaches_its_height_and_has_zero_slope_at_both_ends():
    t = np.linspace(0.0, 0.02, 2001)
    s = smooth_step(t, 0.005, 2.0, 0.01)
    assert s[0] == 0.0 and s[-1] == 2.0
    assert np.all(np.diff(s) >= 0)
    slope = np.diff(s) / np.diff(t)
    peak = np.pi / 2 * 2.0 / 0.01  # raised-cosine peak slope, height * pi / (2 * rise)
    assert slope.max() == pytest.approx(peak, rel=1e-3)
    # One knot (1e-5 s = 0.1 % of the rise) into the edge, the slope is still ~sin(pi * 0.001) of the peak.
    first, last = np.argmax(slope > 0), len(slope) - 1 - np.argmax(slope[::-1] > 0)
    assert slope[first] < 0.01 * peak and slope[last] < 0.01 * peak


def test_bench_sequence_pressurises_slowly_returns_to_zero_then_repeats_the_stimuli():
    sc = builtin_scenario("bench-sequence", half_stroke=0.04)
    assert sc.duration == pytest.approx(60.0)
    sig = sc.inputs()
    t, cmd, ps = sig.time, sig.values["position_command"], sig.values["supply_pressure"]
    full = DEFAULT_INPUTS["supply_pressure"]
    assert ps[0] == pytest.approx(0.1 * full) and ps[np.searchsorted(t, 5.0)] == pytest.approx(full)
    assert np.all(np.diff(ps) >= 0)
    assert cmd[np.searchsorted(t, 5.0)] == pytest.approx(0.3 * 0.04)  # slow ramp to 30 % half stroke
    assert cmd[np.searchsorted(t, 8.5)] == pytest.approx(0.0)  # back to the mechanical zero
    kinds = [s.kind for s in sc.segments]
    assert kinds.count("sine") >= 6 and kinds.count("step") >= 6 and kinds.count("ramp") >= 6
    freqs = {s.frequency for s in sc.segments if s.kind == "sine"}
    assert len(freqs) >= 3
    assert np.max(np.abs(cmd)) <= 0.4 * 0.04 + 1e-12
    # The command is continuous: no jump larger than the steepest smoothed edge allows between knots.
    max_jump = np.pi / 2 * 0.5 * 0.04 / 5e-3 * np.diff(t).max()
    assert np.max(np.abs(np.diff(cmd))) <= max_jump * 1.001


def test_duration_cuts_or_extends_a_scenario():
    assert builtin_scenario("ramp", 2.0).duration == pytest.approx(2.0)
    sc = builtin_scenario("step").with_duration(3.0)
    assert sc.duration == pytest.approx(3.0) and sc.segments[-1].kind == "hold"


def _write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "scen.toml"
    f.write_text(text)
    return f


GOOD = """
name = "leak check"
supply_pressure_bar = 300.0
oil_temperature_degC = 50.0
load_force_kN = 5.0

[[segment]]
type = "ramp"
amplitude_mm = 10.0
duration_s = 2.0
supply_pressure_bar = 345.0

[[segment]]
type = "sine"
amplitude_mm = 1.5
frequency_hz = 2.0
duration_s = 1.0
"""


def test_scenario_file_in_engineering_units_becomes_si_signals(tmp_path):
    sc = load_scenario_file(_write(tmp_path, GOOD))
    assert sc.name == "leak check" and sc.duration == pytest.approx(3.0)
    sig = sc.inputs()
    t = sig.time
    k2 = np.searchsorted(t, 2.0)
    assert sig.values["supply_pressure"][0] == pytest.approx(300e5)
    assert sig.values["supply_pressure"][k2] == pytest.approx(345e5)
    assert sig.values["oil_temperature"][0] == pytest.approx(323.15)
    assert sig.values["load_force"][0] == pytest.approx(5e3)
    assert sig.values["position_command"][k2] == pytest.approx(0.010)
    k = np.searchsorted(t, 2.125)  # a quarter period of 2 Hz into the sine
    assert sig.values["position_command"][k] == pytest.approx(0.010 + 0.0015, rel=1e-6)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('[[segment]]\ntype = "sine"\namplitud_mm = 2\nduration_s = 1\n',
         "key segment[0].amplitud_mm: unknown key"),
        ('supply = 3\n[[segment]]\ntype = "hold"\nduration_s = 1\n', "key supply: unknown key"),
        ('[[segment]]\ntype = "chirp"\nduration_s = 1\n',
         "key segment[0].type: Input should be 'hold', 'step', 'ramp' or 'sine'"),
        ('[[segment]]\ntype = "hold"\nduration_s = -1\n',
         "key segment[0].duration_s: Input should be greater than 0"),
        ("name = 'x'\n", "key segment: Field required"),
    ],
)
def test_bad_scenario_files_give_one_line_naming_the_key(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(BadInputError) as err:
        load_scenario_file(path)
    assert str(err.value) == f"{path}: {message}"


def test_unknown_scenario_name_and_missing_file():
    with pytest.raises(BadInputError, match="unknown scenario 'stair'"):
        resolve_scenario("stair")
    with pytest.raises(BadInputError, match="no such scenario file"):
        resolve_scenario("/nonexistent/x.toml")


def test_the_schema_example_in_the_module_documentation_is_a_valid_scenario(tmp_path):
    import workbench.simulation.scenarios as module

    doc = module.__doc__
    start = doc.rfind("\n", 0, doc.index("name = ")) + 1
    text = textwrap.dedent(doc[start:doc.index("Steps have a raised-cosine")])
    sc = load_scenario_file(_write(tmp_path, text))
    assert [s.kind for s in sc.segments] == ["ramp", "sine", "hold"]
    assert sc.duration == pytest.approx(30.0)  # duration_s = 30 extends the 9 s of segments by a hold
    assert sc.load_force == 0.0 and sc.segments[0].load_force == pytest.approx(10e3)
