"""Units out, by one rule (README, "A session at the bench"): a quantity the user typed comes back in the unit
they typed, with the engineering default next to it; every other figure is in its engineering unit with the
unit named (bar, mm, L/min, kN, bar/mm, Hz, ...); one frequency unit (Hz) per output. Checked for every printed
figure of `linearize` and `simulate` (terminal and --json) against the SI of their result folders, converted by
hand (the fit's are in tests/test_usability_examples.py, on the suite's one fit)."""

import json
import math
import re

import pyarrow.parquet as pq
import pytest

from bench_data.units import BAR, LPM
from workbench.cli import main
from workbench.model.leakage import parse_leakage
from workbench.model.parameters import ParameterSet

PSI = 6894.757293168  # Pa per psi (NIST SP 811)
GALLON = 3.785411784e-3  # m^3 per US gallon (exact by definition)
INCH = 25.4e-3  # m (exact)
NOMINAL = ParameterSet.nominal()

#: Engineering units a figure may carry (anything else is a unit the user typed, checked where it is typed).
ENGINEERING = {"bar", "mm", "um", "L/min", "kN", "bar/mm", "(L/min)/mm", "(L/min)/bar", "Hz", "dB", "deg",
               "um/bar", "mm/mA", "kN/mm", "(bar/mm)/(L/min)", "% of stall", "degC", "1"}


def test_a_leakage_typed_in_gallons_is_echoed_in_gallons_with_litres_next_to_it():
    level = parse_leakage("0.8 gal/min @ 3900 psi", NOMINAL)
    flow_lpm = 0.8 * GALLON / 60 / LPM  # 3.028 L/min by hand
    assert level.flow / LPM == pytest.approx(flow_lpm, rel=1e-12)
    assert level.reference_pressure == pytest.approx(3900 * PSI, rel=1e-12)
    assert level.describe() == (f"leakage 0.8 gal/min ({flow_lpm:.3g} L/min) at 3900 psi "
                                f"({3900 * PSI / BAR:.4g} bar) = seal gap {level.gap * 1e6:.3g} um at 40 °C")
    d = level.to_dict()
    assert (d["given_value"], d["given_unit"]) == (pytest.approx(0.8, rel=1e-12), "gal/min")
    assert d["flow_L_min"] == pytest.approx(flow_lpm, rel=1e-12)
    assert (d["reference_pressure_given"], d["reference_pressure_unit"]) == (pytest.approx(3900), "psi")
    # the engineering spellings are not echoed twice
    assert parse_leakage("3.03 lpm", NOMINAL).describe() == \
        "leakage 3.03 L/min at 270 bar = seal gap 23.4 um at 40 °C"
    assert "given_unit" not in parse_leakage("3.03 L/min @ 270 bar", NOMINAL).to_dict()
    assert parse_leakage("0.0234 mm", NOMINAL).describe().startswith("leakage seal gap 0.0234 mm (23.4 um) = ")


@pytest.fixture(scope="module")
def linearized(tmp_path_factory):
    out = tmp_path_factory.mktemp("lin") / "lin"
    at = "ps=3000 psi, load=30 %, x=0 mm, leak=0.8 gal/min, T=313.15 K"
    import contextlib
    import io

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(["linearize", "--at", at, "--sweep", "ps=2000:3000 psi:2", "--out", str(out), "--json"]) == 0
    return json.loads(buffer.getvalue()), json.loads((out / "summary.json").read_text())


def test_linearize_json_gives_typed_quantities_in_their_units_and_the_rest_in_engineering_units(linearized):
    result, si = linearized
    op = result["operating_point"]
    assert op["supply_pressure"] == {"value": pytest.approx(3000.0, rel=1e-12), "unit": "psi",
                                     "engineering": {"value": pytest.approx(3000 * PSI / BAR, rel=1e-12),
                                                     "unit": "bar"}}
    assert op["oil_temperature"]["unit"] == "K" and op["oil_temperature"]["engineering"] == {
        "value": pytest.approx(40.0, abs=1e-9), "unit": "degC"}
    assert op["load"] == {"value": pytest.approx(30.0), "unit": "% of stall"}  # typed in the default: once
    assert op["rod_position"] == {"value": 0.0, "unit": "mm"}
    assert result["leakage"]["given_unit"] == "gal/min" and result["leakage"]["given_value"] == pytest.approx(0.8)
    figures = result["figures"]
    by_hand = {"Kp": si["Kp"] / BAR / 1e3, "Kq": si["Kq"] / LPM / 1e3, "Kc": si["Kc"] / LPM * BAR,
               "f_h": si["omega_h"] / (2 * math.pi), "load": si["load_force"] / 1e3,
               "delta_p": si["delta_p"] / BAR,
               "seal_gap": si["seal_gap"] * 1e6, "hydraulic_stiffness": si["hydraulic_stiffness"] / 1e6,
               "leak_feature": si["leak_feature"] * 1e6 * BAR, "bandwidth": si["bandwidth_hz"]}
    for name, value in by_hand.items():
        assert figures[name]["value"] == pytest.approx(value, rel=1e-12), name
    for name, fig in figures.items():
        assert fig["unit"] in ENGINEERING, (name, fig)
    assert not re.search(r"rad/s", json.dumps(result))  # one frequency unit: Hz
    sweep = result["sweep"]
    assert sweep["unit"] == "psi" and [p["value"] for p in sweep["points"]] == pytest.approx([2000.0, 3000.0])
    assert all(u in ENGINEERING for u in sweep["units"].values())


def test_linearize_terminal_rows_carry_their_units(linearized, capsys):
    from workbench.cli.linearize import _render

    result, _ = linearized
    _render(result)
    text = capsys.readouterr().out
    assert re.search(r"at: supply_pressure\s+│ 3000 psi \(206\.8 bar\)", text)
    assert re.search(r"at: oil_temperature\s+│ 313\.1 K \(40 degC\)", text)
    assert "0.8 gal/min (3.03 L/min) at 270 bar" in text
    rows = re.findall(r"│ (\S+)\s+│ (\S+) ?([^│]*?)\s*│", text)
    assert len(rows) >= len(result["figures"])
    for name, number, unit in rows:
        if name in ("leakage", "│") or name.startswith("at:") or not re.fullmatch(r"[-+0-9.e]+", number):
            continue
        assert unit.split(" (")[0] in ENGINEERING | {""}, (name, unit)
        assert unit or name == "zeta_h", name  # only the damping ratio is dimensionless
    assert "rad/s" not in text
    heads = text.split("sweep of supply_pressure [psi]:")[1].splitlines()[1]
    assert "f_h [Hz]" in heads and "Kp_system [bar/mm]" in heads


def test_simulate_echoes_values_typed_in_other_units_and_prints_engineering_units(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "--scenario", "step", "--duration", "0.05s", "--rate", "500", "--fault",
                 "leakage=0.8 gal/min", "--param", "stroke_half=1.4 in", "--param", "rod_mass=12.5 kg",
                 "--out", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    flow_lpm = 0.8 * GALLON / 60 / LPM
    assert f"--param stroke_half: 1.4 in = {1.4 * INCH * 1e3:.6g} mm" in captured.err
    assert "rod_mass" not in captured.err  # typed in the table's engineering unit: nothing to echo
    assert f"--fault leakage: leakage 0.8 gal/min ({flow_lpm:.3g} L/min) at 270 bar = seal gap " in captured.err
    summary = json.loads(captured.out)
    table = pq.read_table(out / "signals.parquet").to_pydict()
    assert summary["max_p1_bar"] == pytest.approx(max(table["p1"]) / BAR, rel=1e-9)
    assert summary["max_abs_rod_position_mm"] == pytest.approx(max(map(abs, table["rod_position"])) * 1e3,
                                                               rel=1e-9, abs=1e-12)
    unitless = {"integrator", "samples", "real_time_factor", "out", "scenario", "notes", "signals", "method"}
    suffixes = ("_s", "_mm", "_bar", "_mA", "_L_min", "_MB", "_Hz", "_kN", "_degC", "_um")
    for key in summary:
        assert key in unitless or key.endswith(suffixes), key
    assert not any(key.endswith(("_Pa", "_m", "_m3_s", "_rad_s")) for key in summary)
