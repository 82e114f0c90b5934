"""One leakage vocabulary: a seal gap or a flow at a reference pressure gives the same model input everywhere,
converted by the model's own leak law at the oil temperature in force and echoed once."""

import json

import pyarrow.parquet as pq
import pytest

from bench_data.errors import BadInputError
from bench_data.units import BAR, LPM
from workbench.cli import main
from workbench.cli.words import leakage_in_at, parameters_from_cli
from workbench.model.leakage import gap_for_leak_flow, leak_flow, parse_leakage
from workbench.model.parameters import ParameterSet

NOMINAL = ParameterSet.nominal()


def test_a_flow_at_the_default_and_at_the_stated_270_bar_and_its_gap_are_one_model_input():
    default = parse_leakage("3.03 L/min", NOMINAL)
    stated = parse_leakage("3.03 L/min @ 270 bar", NOMINAL)
    assert default.gap == stated.gap
    # the gap it gives leaks 3.03 L/min at 270 bar and 40 degC through Eq. 5 (the model's law, solved forward)
    assert leak_flow(default.gap, 270 * BAR, NOMINAL, 313.15) == pytest.approx(3.03 * LPM, rel=1e-9)
    as_gap = parse_leakage(f"{default.gap * 1e6!r} um", NOMINAL)
    assert as_gap.gap == pytest.approx(default.gap, rel=1e-12)
    assert as_gap.flow == pytest.approx(3.03 * LPM, rel=1e-9)
    # a flow quoted at another pressure: the same gap when the number is that gap's flow at that pressure
    at_200 = leak_flow(default.gap, 200 * BAR, NOMINAL, 313.15) / LPM
    assert parse_leakage(f"{at_200!r} L/min @ 200 bar", NOMINAL).gap == pytest.approx(default.gap, rel=1e-9)
    assert parse_leakage(f"{at_200 * 60!r} L/h @ 2.9e7 Pa", NOMINAL).reference_pressure == 2.9e7


def test_the_conversion_agrees_with_the_linear_trims_own_solver():
    """workbench.linear.trim solves the same Eq. 5 through the built CasADi model (another implementation)."""
    import numpy as np

    from workbench.linear import roles
    from workbench.linear.trim import seal_gap_for_flow
    from workbench.model.ehsa import default_model

    model = default_model()
    p = np.asarray(roles.param_vector(model, NOMINAL), float).copy()
    for flow_lpm in (0.5, 3.03, 6.0):
        trim_gap = seal_gap_for_flow(model, NOMINAL, p, flow_lpm * LPM)
        assert parse_leakage(f"{flow_lpm} L/min", NOMINAL).gap == pytest.approx(trim_gap, rel=1e-6)


def test_the_oil_temperature_in_force_changes_the_gap_of_a_flow():
    cold = parse_leakage("3.03 L/min", NOMINAL, temperature=313.15)
    hot = parse_leakage("3.03 L/min", NOMINAL, temperature=353.15)
    assert hot.gap < cold.gap  # thinner oil: a smaller gap leaks as much
    assert hot.gap == pytest.approx(gap_for_leak_flow(3.03 * LPM, NOMINAL, 270 * BAR, 353.15), rel=1e-12)
    assert hot.describe().endswith("at 80 °C")


def test_the_echo_line_names_both_spellings_and_the_reference_pressure():
    assert parse_leakage("3.03 L/min", NOMINAL).describe() == \
        "leakage 3.03 L/min at 270 bar = seal gap 23.4 um at 40 °C"
    assert parse_leakage("20 um", NOMINAL).describe() == "leakage seal gap 20 um = 1.98 L/min at 270 bar at 40 °C"


@pytest.mark.parametrize(("text", "message"), [
    ("3 bar", "'3 bar' is neither a seal gap (um, mm) nor a flow (L/min, optionally '@ 270 bar')"),
    ("20 um @ 270 bar", "a reference pressure ('@ ...') goes with a flow, not with a seal gap"),
    ("-1 L/min", "a leakage cannot be negative, got '-1 L/min'"),
    ("3 L/min @ 0 bar", "the reference pressure must be positive, got '0 bar'"),
    ("3 L/min @ 2 mm", "'2 mm' is a length, expected a pressure (Pa)"),
])
def test_bad_leakage_text_is_one_error_naming_the_key(text, message):
    with pytest.raises(BadInputError) as err:
        parse_leakage(text, NOMINAL, where="leak")
    assert err.value.where == "leak"
    assert err.value.what == message


def test_a_flow_beyond_the_seal_model_is_refused_with_its_range():
    with pytest.raises(BadInputError, match=r"5000 L/min at 270 bar is beyond the seal model's range \(< "):
        parse_leakage("5000 L/min", NOMINAL)


def test_fault_and_param_spellings_set_the_same_seal_gap_and_echo_once():
    lines: list[str] = []
    by_fault = parameters_from_cli((), ["leakage=3.03 L/min @ 270 bar"], echo=lines.append)
    by_param = parameters_from_cli(["h_leak=3.03 L/min"], ())
    assert by_fault["h_leak"] == by_param["h_leak"] == parse_leakage("3.03 L/min", NOMINAL).gap
    assert lines == ["--fault leakage: leakage 3.03 L/min at 270 bar = seal gap 23.4 um at 40 °C"]
    assert parameters_from_cli((), ["leakage=20 um"])["h_leak"] == pytest.approx(20e-6, rel=1e-12)
    with pytest.raises(BadInputError) as err:
        parameters_from_cli((), ["leakage=3 L/min/bar"])
    assert err.value.where == "--fault leakage"


def test_linearize_at_takes_the_same_spellings_at_its_oil_temperature():
    op, level = leakage_in_at("ps=345 bar, leak=3.03 L/min @ 270 bar, T=80 degC", NOMINAL)
    assert op.seal_gap == level.gap == parse_leakage("3.03 L/min", NOMINAL, temperature=353.15).gap
    assert op.leak_flow is None
    op, level = leakage_in_at("ps=345 bar, x=0 mm", NOMINAL)
    assert level is None and op.seal_gap is None
    with pytest.raises(BadInputError, match="given twice"):
        leakage_in_at("leak=1 L/min, leak=2 um", NOMINAL)


def test_simulate_with_a_leakage_flow_echoes_it_and_writes_the_bench_channels(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "--scenario", "step", "--duration", "0.05s", "--rate", "500",
                 "--fault", "leakage=3.03 L/min", "--out", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err.count("leakage 3.03 L/min at 270 bar = seal gap 23.4 um at 40 °C") == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["notes"] == ["--fault leakage: leakage 3.03 L/min at 270 bar = seal gap 23.4 um at 40 °C"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["parameter_values"]["h_leak"] == parse_leakage("3.03 L/min", NOMINAL).gap
    # by default only the bench channels, float64, zstd, each column's SI unit in the schema
    from bench_data.channels import CHANNELS

    table = pq.read_table(out / "signals.parquet")
    assert set(table.column_names) <= set(CHANNELS) and "leak_flow" not in table.column_names
    assert {"time", "rod_position", "p1", "p2", "spool_position"} <= set(table.column_names)
    assert not (out / "states.parquet").exists()
    assert table.schema.field("p1").metadata == {b"unit": b"Pa"}
    assert all(str(f.type) == "double" for f in table.schema)
    assert pq.ParquetFile(out / "signals.parquet").metadata.row_group(0).column(0).compression == "ZSTD"
    assert json.loads(captured.out)["signals_file_MB"] > 0
