"""Operating points in engineering units: `--at` and `--sweep` parsing, checked against hand conversions."""

from __future__ import annotations

import pytest

from bench_data.errors import BadInputError
from workbench.linear.spec import parse_at, parse_sweep


def test_at_converts_engineering_units_to_si():
    op = parse_at("ps=5000 psi, pr=5 bar, load=30 %, x=-12.5 mm, leak=3.03 L/min, T=40 degC")
    assert op.supply_pressure == pytest.approx(5000 * 6894.757293168)  # Pa (NIST SP 811)
    assert op.return_pressure == 5e5 and op.load_fraction == pytest.approx(0.3) and op.load_force is None
    assert op.rod_position == pytest.approx(-12.5e-3)
    assert op.leak_flow == pytest.approx(3.03e-3 / 60) and op.seal_gap is None
    assert op.oil_temperature == pytest.approx(313.15)


def test_a_length_for_leak_is_a_seal_gap_and_a_force_for_load_is_newtons():
    op = parse_at("leak=23 um, load=46 kN, T=300 K", ("fault_magnet",))
    assert op.seal_gap == pytest.approx(23e-6) and op.leak_flow is None
    assert op.load_force == pytest.approx(46e3) and op.load_fraction is None
    assert op.oil_temperature == 300.0
    assert parse_at("fault_magnet=0.2", ("fault_magnet",)).faults == {"fault_magnet": 0.2}


def test_sweep_spans_both_ends_evenly_in_si_and_in_its_unit():
    spec = parse_sweep("leak=0:6 L/min:13")
    assert len(spec.values) == 13 and spec.display[6] == pytest.approx(3.0) and spec.unit == "L/min"
    assert spec.values[-1] == pytest.approx(1e-4)  # 6 L/min in m^3/s
    temps = parse_sweep("T=20 degC:80 degC:3")
    assert temps.values == pytest.approx((293.15, 323.15, 353.15)) and temps.display == pytest.approx((20, 50, 80))


@pytest.mark.parametrize(("text", "message"), [
    ("ps=-3 bar", "ps: must be positive"),
    ("leak=-1 L/min", "leak: leakage cannot be negative"),
    ("load=100 %", "load: 100 % is at or beyond stall: no equilibrium exists"),
    ("T=40", "T: unit '(none)' is not accepted here (use K, degC, °C)"),
    ("x=1 mm, x=2 mm", "x: given twice"),
    ("fault_magnet=0.2", "fault_magnet: unknown operating-point key"),
])
def test_malformed_at_names_its_key(text, message):
    with pytest.raises(BadInputError) as err:
        parse_at(text)
    assert str(err.value).startswith(message)
