"""The parameter table: TOML round trip in engineering units, exact errors, production-tolerance draws."""

from __future__ import annotations

import numpy as np
import pytest

from bench_data.errors import BadInputError
from bench_data.units import convert, parse_quantity
from workbench.model.parameters import FAULT_NAMES, ParameterSet

NOMINAL = ParameterSet.nominal()


def test_every_parameter_is_documented_and_within_its_bounds():
    for par in NOMINAL:
        assert par.lower <= par.value <= par.upper, par.name
        assert par.source and par.description and par.unit and par.eng_unit, par.name
        assert par.sigma >= 0
        convert(1.0, par.unit, par.eng_unit)  # the engineering unit has the SI unit's dimension


def test_faults_are_zero_when_healthy_and_untoleranced():
    expected = {"fault_feedback_spring", "fault_magnet", "fault_jet_pipe_distortion", "fault_jet_pipe_blockage",
                "fault_lvdt_short", "fault_winding_short", "fault_bypass_blockage"}
    assert set(FAULT_NAMES) == expected
    for name in FAULT_NAMES + tuple("b_" + n for n in FAULT_NAMES):
        assert NOMINAL[name] == 0.0 and NOMINAL.spec(name).sigma == 0.0


def test_toml_round_trip_in_engineering_units(tmp_path):
    changed = NOMINAL.replace(h_leak=23.4e-6, oil_temperature_ref=330.0, fault_magnet=0.25,
                              coil_inductance=0.123456789)
    path = tmp_path / "unit.toml"
    changed.to_toml(path)
    text = path.read_text()
    assert 'h_leak = "23.4 um"' in text  # engineering units on disk
    assert 'oil_temperature_ref = "56.85 degC"' in text
    back = ParameterSet.from_toml(path)
    assert back.names == changed.names
    np.testing.assert_allclose(back.values, changed.values, rtol=1e-13, atol=0)


def test_toml_partial_file_keeps_the_other_values(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('[parameters]\nbulk_modulus_ref = "1.6 GPa"\npiston_area_extend = "46 cm^2"\n')
    ps = ParameterSet.from_toml(path)
    assert ps["bulk_modulus_ref"] == pytest.approx(1.6e9)
    assert ps["piston_area_extend"] == pytest.approx(46e-4)
    assert ps["h_leak"] == NOMINAL["h_leak"]


def test_unknown_parameter_gives_the_exact_error(tmp_path):
    with pytest.raises(BadInputError) as err:
        NOMINAL.replace(h_leek=1e-5)
    assert str(err.value) == "h_leek: unknown parameter (see workbench.model.parameters)"
    with pytest.raises(BadInputError) as err:
        NOMINAL["no_such"]
    assert str(err.value) == "no_such: unknown parameter (see workbench.model.parameters)"
    path = tmp_path / "bad.toml"
    path.write_text('[parameters]\nh_leek = "10 um"\n')
    with pytest.raises(BadInputError) as err:
        ParameterSet.from_toml(path)
    assert str(err.value) == f"{path}: h_leek: unknown parameter"


def test_bad_values_give_one_line_errors(tmp_path):
    with pytest.raises(BadInputError) as err:
        NOMINAL.replace(fault_magnet=1.5)
    assert str(err.value) == "fault_magnet: value 1.5 dimensionless outside its bounds [0, 0.9] dimensionless"
    with pytest.raises(BadInputError) as err:
        parse_quantity("345 kg", "Pa", "supply")
    assert str(err.value) == "supply: '345 kg' is a mass, expected a pressure (Pa)"
    with pytest.raises(BadInputError) as err:
        parse_quantity("bar 345", "Pa", "supply")
    assert str(err.value) == "supply: 'bar 345' is not a number with a unit"
    path = tmp_path / "bad.toml"
    path.write_text('[parameters]\nh_leak = "3 bar"\n')
    with pytest.raises(BadInputError) as err:
        ParameterSet.from_toml(path)
    assert str(err.value) == f"{path}: h_leak: '3 bar' is a pressure, expected a length (m)"


def test_engineering_units_convert_with_offsets():
    assert parse_quantity("345 bar", "Pa", "x") == pytest.approx(345e5)
    assert parse_quantity("40 degC", "K", "x") == pytest.approx(313.15)
    assert parse_quantity("3.03 L/min", "m^3/s", "x") == pytest.approx(3.03e-3 / 60)
    assert parse_quantity("5000 psi", "Pa", "x") == pytest.approx(344.7379e5, rel=1e-6)


def test_draw_is_seeded_clipped_and_follows_sigma():
    a = NOMINAL.draw(np.random.default_rng(7))
    b = NOMINAL.draw(np.random.default_rng(7))
    assert np.array_equal(a.values, b.values)
    assert not np.array_equal(a.values, NOMINAL.values)
    fixed = [i for i, par in enumerate(NOMINAL) if par.sigma == 0]
    assert np.array_equal(a.values[fixed], NOMINAL.values[fixed])
    rng = np.random.default_rng(1)
    draws = np.array([NOMINAL.draw(rng, names=["bulk_modulus_ref"])["bulk_modulus_ref"] for _ in range(4000)])
    spec = NOMINAL.spec("bulk_modulus_ref")
    assert abs(draws.mean() - spec.value) < 4 * spec.sigma / np.sqrt(draws.size)
    assert draws.std() == pytest.approx(spec.sigma, rel=0.05)
    wide = ParameterSet(tuple(p if p.name != "spool_underlap" else p.__class__(
        p.name, p.value, p.unit, p.eng_unit, 100.0, p.lower, p.upper, p.group, p.source, p.description)
        for p in NOMINAL))
    clipped = np.array([wide.draw(rng, names=["spool_underlap"])["spool_underlap"] for _ in range(50)])
    assert set(np.round(clipped, 12)) <= {round(p, 12) for p in (NOMINAL.spec("spool_underlap").lower,
                                                                     NOMINAL.spec("spool_underlap").upper)}


def test_engineering_table_rows():
    rows = {row["name"]: row for row in NOMINAL.eng_table()}
    assert len(rows) == len(NOMINAL)
    assert rows["piston_area_extend"]["value"] == pytest.approx(45.0)
    assert rows["piston_area_extend"]["unit"] == "cm^2"
    assert rows["bulk_modulus_ref"]["sigma"] == pytest.approx(0.05)  # GPa
    assert rows["oil_temperature_ref"]["value"] == pytest.approx(40.0)  # degC: the offset applies to values ...
    assert rows["oil_temperature_ref"]["sigma"] == 0.0  # ... not to tolerances (0 K stays 0 degC wide)
