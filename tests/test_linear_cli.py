"""`workbench linearize`: the result folder it writes (read back by the report engine) and its bad-input lines."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from workbench.cli import main

AT = "ps=345 bar, load=30 %, x=0 mm, leak=0 L/min, T=40 degC"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("lin") / "nominal"
    assert main(["linearize", "--at", AT, "--sweep", "leak=0:6 L/min:3", "--out", str(out), "--json"]) == 0
    return out


def test_summary_holds_the_headline_numbers_in_si(folder):
    s = json.loads((folder / "summary.json").read_text())
    assert s["kind"] == "linearize"
    for key in ("Kq", "Kc", "Kp", "omega_h", "zeta_h", "gain_margin_db", "phase_margin_deg", "gain_crossover_hz",
                "phase_crossover_hz", "bandwidth_hz"):
        assert isinstance(s[key], float) and np.isfinite(s[key]) and s[key] > 0, key
    assert s["Kp"] == pytest.approx(s["Kq"] / s["Kc"], rel=1e-12)
    op = s["operating_point"]
    assert op["supply_pressure"] == 345e5 and op["load_fraction"] == pytest.approx(0.3)
    assert op["oil_temperature"] == pytest.approx(313.15) and op["leakage"] < 1e-9  # m^3/s: "no leakage"
    assert s["margins"]["phase_deg"] == s["phase_margin_deg"]
    assert s["margins"]["gain_crossover_rad_s"] == pytest.approx(2 * np.pi * s["gain_crossover_hz"])


def test_sweep_is_listed_per_point_with_its_value(folder):
    s = json.loads((folder / "summary.json").read_text())
    assert s["sweep_variable"] == "leakage" and s["sweep_unit"] == "m^3/s"
    values = [p["value"] for p in s["sweep"]]
    assert values == pytest.approx([0.0, 3 / 6e4, 6 / 6e4])
    kp = [p["Kp_system"] for p in s["sweep"]]
    assert kp[0] > kp[1] > kp[2]
    assert all(p["dKp_system_dvalue"] < 0 for p in s["sweep"])
    table = pq.read_table(folder / "sweep.parquet").to_pydict()
    assert table["Kp_system"] == pytest.approx(kp)


def test_state_space_and_figures_are_written(folder):
    import xml.etree.ElementTree as ET

    ss = json.loads((folder / "state_space.json").read_text())
    n = len(ss["states"])
    A = np.array(ss["A"])
    assert A.shape == (n, n)
    assert np.array(ss["B"]).shape == (n, len(ss["inputs"]))
    assert "position_command" in ss["inputs"] and "rod_position" in ss["outputs"]
    # every closed-loop pole of the summary is an eigenvalue of the written whole-model A (numpy, here), and
    # the loop is stable
    eig = np.linalg.eigvals(A)
    poles = json.loads((folder / "summary.json").read_text())["closed_loop_poles"]
    assert poles
    for re_, im in poles:
        pole = complex(re_, im)
        assert np.min(np.abs(eig - pole)) <= 1e-3 * max(1.0, abs(pole)), pole
        assert re_ < 0
    for stem in ("bode", "poles", "step", "sweep"):
        assert ET.parse(folder / f"{stem}.svg").getroot().tag.endswith("svg")
        assert (folder / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["command"] == "linearize" and manifest["config"]["at"] == AT


def test_the_report_engine_reads_the_folder(folder):
    from reports.folders import load_folder
    from reports.sections import linear

    loaded = load_folder(folder)
    margins = linear.margins_table(loaded)
    assert all(row[1] != "—" and row[1] for row in margins.rows)
    assert len(linear.sweep_table(loaded).rows) == 3


@pytest.mark.parametrize(("args", "line"), [
    (["--at", "ps=345 bar, load=thirty %"], "error: load: cannot read 'thirty %' as a number with a unit"),
    (["--at", "ps=345 mm"], "error: ps: unit 'mm' is not accepted here"),
    (["--at", "speed=3 mm"], "error: speed: unknown operating-point key"),
    (["--sweep", "leak=0:6 L/min"], "error: leak: expected START:STOP UNIT:COUNT, got '0:6 L/min'"),
    (["--sweep", "leak=0:6 L/min:many"], "error: leak: sweep count 'many' is not an integer"),
    (["--at", "load=120 %"], "error: load: 120 % is at or beyond stall: no equilibrium exists"),
])
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, args, line):
    out = tmp_path / "never"
    assert main(["linearize", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(line) and "\n" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_calibrated_parameter_file_reaches_the_loop(tmp_path, folder):
    # twice the proportional gain: the loop's crossover (on its -20 dB/decade stretch) moves up about twice
    from workbench.model.parameters import ParameterSet

    kp = 2 * ParameterSet.nominal()["controller_kp"]  # A/m = mA/mm
    params = tmp_path / "calibrated.toml"
    params.write_text(f'[parameters]\ncontroller_kp = "{kp} mA/mm"\n', encoding="utf-8")
    out = tmp_path / "stiff"
    assert main(["linearize", "--params-file", str(params), "--at", AT, "--out", str(out)]) == 0
    base = json.loads((folder / "summary.json").read_text())
    stiff = json.loads((out / "summary.json").read_text())
    assert stiff["gain_crossover_hz"] / base["gain_crossover_hz"] == pytest.approx(2.0, rel=0.15)
    assert str(params) in json.loads((out / "manifest.json").read_text())["inputs"]


def test_an_unstable_loop_is_reported_as_an_anomaly(tmp_path):
    # the nominal loop has ~12-15 dB of gain margin at 1.5-2 mA/mm: 20 mA/mm (+20 dB or more) destabilises it
    params = tmp_path / "hot.toml"
    params.write_text('[parameters]\ncontroller_kp = "20 mA/mm"\n', encoding="utf-8")
    out = tmp_path / "hot"
    assert main(["linearize", "--params-file", str(params), "--at", AT, "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["warnings"] and s["warnings"][0].startswith("closed loop unstable (2 right-half-plane poles)")
    assert any(pole["re"] > 0 for pole in s["poles"])
