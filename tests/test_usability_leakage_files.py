"""The one leakage vocabulary in files: a scenario's `leakage`, the fleet config's leakage levels and end of life,
and the DOE's leakage factors and `setup.parameters.h_leak` take a seal gap, a flow, or a flow at a stated
pressure; every spelling of one level gives the same model input (h_leak to 1e-12 relative), a plain number
keeps its documented unit, and a bad spelling is one line naming the file and the key (exit 2)."""

import json

import pytest

from bench_data.errors import BadInputError
from bench_data.units import BAR, LPM
from workbench.cli import main
from workbench.model.leakage import gap_for_leak_flow, leak_flow, parse_leakage
from workbench.model.parameters import ParameterSet

NOMINAL = ParameterSet.nominal()
GAP = gap_for_leak_flow(3.03 * LPM, NOMINAL)  # m: the gap that passes 3.03 L/min at 270 bar, 40 degC (Eq. 5)
AT_200 = leak_flow(GAP, 200 * BAR, NOMINAL, 313.15) / LPM  # L/min: the same gap's flow at 200 bar


def _spellings(gap: float, at_200: float) -> list[str]:
    return [f"{gap * 1e6!r} um", f"{gap * 1e3!r} mm", "3.03 L/min", "3.03 L/min @ 270 bar", "3.03 lpm",
            f"{at_200!r} L/min @ 200 bar", f"{at_200 / 60!r} L/s @ 2e7 Pa"]


# --- scenario files -------------------------------------------------------------------------------------------

def _scenario(tmp_path, leakage, name="leaky.toml", temperature=40.0):
    path = tmp_path / name
    value = json.dumps(leakage) if isinstance(leakage, str) else repr(leakage)
    path.write_text(f'name = "leaky hold"\noil_temperature_degC = {temperature}\nleakage = {value}\n'
                    '[[segment]]\ntype = "hold"\nduration_s = 0.05\n')
    return path


def test_a_scenarios_leakage_in_every_spelling_is_one_seal_gap(tmp_path):
    from workbench.simulation.scenarios import load_scenario_file, scenario_leakage

    for i, text in enumerate(_spellings(GAP, AT_200)):
        scen = load_scenario_file(_scenario(tmp_path, text, f"s{i}.toml"))
        assert scenario_leakage(scen, NOMINAL).gap == pytest.approx(GAP, rel=1e-12), text
    # a plain number is a seal gap in m (parse_leakage's documented unit)
    assert scenario_leakage(load_scenario_file(_scenario(tmp_path, GAP, "plain.toml")), NOMINAL).gap == GAP
    # converted at the scenario's oil temperature: thinner oil at 80 degC, a smaller gap for the same flow
    hot = load_scenario_file(_scenario(tmp_path, "3.03 L/min", "hot.toml", temperature=80.0))
    assert scenario_leakage(hot, NOMINAL).gap == pytest.approx(
        gap_for_leak_flow(3.03 * LPM, NOMINAL, 270 * BAR, 353.15), rel=1e-12)
    assert load_scenario_file(_scenario(tmp_path, "3.03 L/min", "none.toml")).with_duration(1.0).leakage


def test_simulate_runs_a_scenarios_leakage_and_echoes_it_once(tmp_path, capsys):
    path = _scenario(tmp_path, "3.03 L/min @ 270 bar")
    out = tmp_path / "sim"
    assert main(["simulate", "--scenario", str(path), "--rate", "500", "--out", str(out), "--json"]) == 0
    err = capsys.readouterr().err
    line = f"{path}: leakage 3.03 L/min at 270 bar = seal gap 23.4 um at 40 °C"
    assert err.count("leakage 3.03 L/min") == 1 and line in err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["parameter_values"]["h_leak"] == pytest.approx(GAP, rel=1e-12)
    assert json.loads((out / "summary.json").read_text())["notes"] == [line]
    # the same seal set twice (file and flag) is refused, nothing written
    rc = main(["simulate", "--scenario", str(path), "--fault", "leakage=1 L/min", "--out", str(tmp_path / "b")])
    assert rc == 2 and not (tmp_path / "b").exists()
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        f"error: {path}: leakage: the scenario file sets the seal's leakage; drop --fault leakage / "
        "--param h_leak or the file's key")


@pytest.mark.parametrize(("text", "message"), [
    ("3 bar", "'3 bar' is neither a seal gap (um, mm) nor a flow (L/min, optionally '@ 270 bar')"),
    ("20 um @ 270 bar", "a reference pressure ('@ ...') goes with a flow, not with a seal gap"),
])
def test_a_bad_scenario_leakage_is_one_line_naming_the_file_and_key(tmp_path, capsys, text, message):
    path = _scenario(tmp_path, text)
    assert main(["simulate", "--scenario", str(path), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip() == f"error: {path}: leakage: {message}"
    assert not (tmp_path / "o").exists()


# --- the fleet config -----------------------------------------------------------------------------------------

LEVELS = {"feedback_spring": [0.1, 0.25, 0.5], "magnets": [0.1, 0.25, 0.5],
          "jet_pipe_distortion": [5.0, 15.0, 30.0], "jet_pipe_blockage": [0.2, 0.4, 0.7],
          "lvdt_short": [0.02, 0.05, 0.15],
          "standby_bypass_blockage": [0.3, 0.6, 0.9]}


def test_fleet_leakage_levels_in_every_spelling_give_one_seal_gap():
    from phm.fleet import FleetConfig, fault_updates, gap_for_leak, leak_at_rating, reference_unit

    base = reference_unit()  # the base unit of the default config converts the texts
    gap = gap_for_leak(base, 3.03 * LPM)
    at_200 = leak_flow(gap, 200 * BAR, base, 313.15) / LPM
    for text in [3.03, *_spellings(gap, at_200)]:
        cfg = FleetConfig.validated({"faults": {"levels": {**LEVELS, "internal_leakage": [1.0, text, 6.0]}},
                                     "wear": {"eol_leak_lpm_270bar": text}})
        level = cfg.faults.levels["internal_leakage"][1]
        assert level == pytest.approx(3.03, rel=1e-12), text  # the campaign's unit: L/min at 270 bar, 40 degC
        assert cfg.wear.eol_leak_lpm_270bar == level
        h = fault_updates(base, "internal_leakage", level)["h_leak"]
        assert h == pytest.approx(gap, rel=1e-12), text
        assert len(cfg.leakage_notes) == (0 if text == 3.03 else 2)
        # the workers receive the converted numbers: validating them again changes nothing
        assert FleetConfig.validated(cfg.model_dump()).faults.levels == cfg.faults.levels
    assert leak_at_rating(base, gap) / LPM == pytest.approx(3.03, rel=1e-12)


def _fleet_toml(tmp_path, internal_leakage: str, eol: str = "6.0") -> str:
    from phm.fleet import QUICK_CONFIG

    text = QUICK_CONFIG.read_text()
    lines = [f"internal_leakage = {internal_leakage}" if line.startswith("internal_leakage") else
             f"eol_leak_lpm_270bar = {eol}" if line.startswith("eol_leak_lpm_270bar") else line
             for line in text.splitlines()]
    path = tmp_path / "fleet.toml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def test_phm_fleet_echoes_the_conversion_and_refuses_a_bad_spelling(tmp_path, capsys):
    # a valid spelling is echoed before the configuration is checked (the end of life below is refused next)
    path = _fleet_toml(tmp_path, '[1.0, "3.03 L/min @ 270 bar", 6.0]', eol='"0.001 L/min"')
    assert main(["phm", "fleet", "--config", path, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "wear.eol_leak_lpm_270bar: leakage 0.001 L/min at 270 bar = seal gap 1.56 um at 40 °C"
    assert err[1].startswith("faults.levels.internal_leakage[1]: leakage 3.03 L/min at 270 bar = seal gap ")
    assert err[2].startswith("error: wear.eol_leak_lpm_270bar: 0.001 L/min is not above the base unit's healthy")
    path = _fleet_toml(tmp_path, '[1.0, "3 L/min at 270 bar", 6.0]')
    assert main(["phm", "fleet", "--config", path, "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"error: {path}: faults.levels.internal_leakage[1]: '3 L/min at 270 bar' is neither a seal gap (um, mm) "
        "nor a flow (L/min, optionally '@ 270 bar')")
    assert not (tmp_path / "o").exists()


# --- DOE factors and setup ------------------------------------------------------------------------------------

def _gap_at_point(sweep) -> list[float]:
    from workbench.doe.responses import point_context

    return [point_context(p["setup"], p["x"]).params["h_leak"] for p in sweep.points()]


def test_doe_leakage_factor_levels_in_every_spelling_set_one_seal_gap():
    from workbench.doe.sweepfile import sweep_from_dict

    def sweep(factor, parameters=None):
        return sweep_from_dict({"responses": ["leak_270bar"], "factor": [{"name": "leakage", **factor}],
                                "design": {"type": "full-factorial"}, "setup": {"parameters": parameters or {}}})

    numbers = sweep({"unit": "L/min", "levels": [3.03]})  # a plain number: its unit's, at 270 bar
    assert _gap_at_point(numbers)[0] == pytest.approx(GAP, rel=1e-12)
    for text in _spellings(GAP, AT_200):
        assert _gap_at_point(sweep({"levels": [text]}))[0] == pytest.approx(GAP, rel=1e-12), text
    stated = sweep({"unit": "L/min @ 200 bar", "levels": [AT_200, 6.0]})
    assert _gap_at_point(stated)[0] == pytest.approx(GAP, rel=1e-12)
    assert stated.factors[0].describe()["reference_pressure_bar"] == 200.0
    assert stated.notes[0].startswith(f"factor leakage: leakage {AT_200:g}, 6 L/min at 200 bar = seal gap 23.4, ")
    # the h_leak parameter: in the factor as a text gap, in the setup in any spelling
    gap_factor = sweep_from_dict({"responses": ["leak_270bar"], "design": {"type": "full-factorial"},
                                  "factor": [{"name": "h_leak", "levels": [f"{GAP * 1e6!r} um"]}]})
    assert _gap_at_point(gap_factor)[0] == pytest.approx(GAP, rel=1e-12)
    for text in ("3.03 L/min @ 270 bar", f"{GAP * 1e6!r} um"):
        setup = sweep({"unit": "%", "levels": [100]} | {"name": "supply"}, {"h_leak": text})
        assert _gap_at_point(setup)[0] == pytest.approx(GAP, rel=1e-12), text
    assert setup.notes == () and sweep({"unit": "%", "levels": [100]} | {"name": "supply"},
                                       {"h_leak": "3.03 L/min"}).notes == (
        "setup.parameters.h_leak: leakage 3.03 L/min at 270 bar = seal gap 23.4 um at 40 °C",)


@pytest.mark.parametrize(("factor", "message"), [
    ({"levels": ["1 L/min", "20 um"]},
     "factor[0] leakage.levels[1]: '20 um' is a seal gap; the factor's levels are flows (one factor holds gaps or "
     "flows)"),
    ({"levels": ["1 L/min", "2 L/min @ 200 bar"]},
     "factor[0] leakage.levels[1]: '2 L/min @ 200 bar' is quoted at another pressure than the factor's 270 bar "
     "(one reference pressure per factor)"),
    ({"levels": ["3 bar"]},
     "factor[0] leakage.levels[0]: '3 bar' is neither a seal gap (um, mm) nor a flow (L/min, optionally "
     "'@ 270 bar')"),
    ({"unit": "L/min @ 0 bar", "levels": [1]},
     "factor[0] leakage: the reference pressure must be positive, got '0 bar'"),
])
def test_a_bad_doe_leakage_spelling_is_one_line_naming_the_file_and_key(tmp_path, capsys, factor, message):
    path = tmp_path / "sweep.toml"
    body = "\n".join(f"{k} = {json.dumps(v)}" for k, v in factor.items())
    path.write_text(f'responses = ["leak_270bar"]\n[[factor]]\nname = "leakage"\n{body}\n'
                    '[design]\ntype = "full-factorial"\n')
    assert main(["doe", "run", str(path), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip() == f"error: {path}: {message}"
    assert not (tmp_path / "o").exists()


def test_the_h_leak_factor_refuses_a_flow_with_the_way_to_give_it():
    from workbench.doe.factors import make_factor

    with pytest.raises(BadInputError) as err:
        make_factor("h_leak", levels=["3 L/min"])
    assert str(err.value) == "factor h_leak: h_leak is a seal gap; give a leakage flow as the 'leakage' factor"
    assert parse_leakage("3 L/min", NOMINAL).given == "flow"
