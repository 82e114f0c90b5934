"""DOE factors (units, bounds), designs (pyDOE3, scipy.stats.qmc) and the sweep file: no model runs here."""

from __future__ import annotations

import itertools
import textwrap

import numpy as np
import pytest

from bench_data.errors import BadInputError
from workbench.doe import designs, load_sweep, make_factor, make_sweep
from workbench.doe.designs import coded_matrix


def test_condition_factors_in_engineering_units_to_si():
    supply = make_factor("supply", unit="%", levels=[85, 100])
    assert (supply.kind, supply.meaning) == ("condition", "fraction") and supply.to_si(85) == pytest.approx(0.85)
    assert make_factor("supply", unit="bar", levels=[300]).to_si(300) == pytest.approx(3.0e7)
    assert make_factor("temperature", unit="degC", levels=[40]).to_si(40) == pytest.approx(313.15)
    leak = make_factor("leakage", unit="L/min", levels=[3])
    assert leak.meaning == "flow" and leak.to_si(3) == pytest.approx(3e-3 / 60)
    assert make_factor("leakage", unit="um", levels=[10]).meaning == "gap"
    visc = make_factor("oil_viscosity_40C", unit="cSt", low=13.5, high=15.5)
    assert visc.kind == "parameter" and visc.to_si(14.3) == pytest.approx(14.3e-6)
    magnet = make_factor("magnet", levels=[0.0, 0.2])
    assert (magnet.kind, magnet.target) == ("fault", "fault_magnet")
    assert make_factor("scenario", levels=["leak-check", "step"]).categorical


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"name": "foo"}, "factor foo: 'foo' is an unknown factor (not a model parameter, fault, operating condition "
                      "(supply, load, temperature, leakage) or scenario setting (scenario, duration))"),
    ({"name": "oil_viscosity_40C", "unit": "cSt", "levels": [14, 20]},
     "factor oil_viscosity_40C.levels[1]: level 20 cSt is outside the bounds of oil_viscosity_40C [13, 16] cSt"),
    ({"name": "supply", "unit": "%", "levels": [120]},
     "factor supply.levels[0]: level 120 % is outside the bounds of supply [50, 110] %"),
    ({"name": "supply", "unit": "barr", "levels": [300]}, "factor supply: unit 'barr' is not a known unit"),
    ({"name": "supply", "unit": "mm", "levels": [1]},
     "factor supply: unit 'mm' is a length; supply takes a fraction (%) or a pressure"),
    ({"name": "oil_viscosity_40C", "unit": "bar", "levels": [1]},
     "factor oil_viscosity_40C: unit 'bar' is not a unit of oil_viscosity_40C (m^2/s)"),
    ({"name": "load", "unit": "%", "low": 50, "high": 20}, "factor load: low (50) must be below high (20)"),
    ({"name": "load", "unit": "%", "levels": [0, 0]}, "factor load.levels: a level is given twice"),
    ({"name": "scenario", "levels": ["nope"]},
     "factor scenario.levels[0]: unknown scenario 'nope' (use leak-check, step, sine, ramp, bench-sequence)"),
    ({"name": "supply", "kind": "parameter", "unit": "%", "levels": [90]},
     "factor supply: 'supply' is a condition, not a parameter"),
])
def test_bad_factors_are_one_clear_error(kwargs, message):
    with pytest.raises(BadInputError) as err:
        make_factor(**kwargs)
    assert str(err.value) == message


def test_full_factorial_is_the_cartesian_product_first_factor_slowest():
    s = make_factor("supply", unit="%", levels=[85, 90, 95, 100])
    ld = make_factor("load", unit="%", levels=[0, 30, 60])
    d = designs.full_factorial([s, ld])
    assert d.rows == tuple(itertools.product([85, 90, 95, 100], [0, 30, 60]))
    assert d.points_si()[4] == {"supply": pytest.approx(0.90), "load": pytest.approx(0.30)}


def test_fractional_factorial_aliases_the_third_factor_with_the_product():
    fs = [make_factor(n, unit="%", low=lo, high=hi) for n, lo, hi in (("supply", 85, 100), ("load", 0, 60))]
    fs.append(make_factor("temperature", unit="degC", low=20, high=60))
    d = designs.fractional_factorial(fs, "a b ab")
    c = coded_matrix(d)
    assert len(d) == 4 and np.array_equal(c[:, 2], c[:, 0] * c[:, 1])
    assert sorted({r[0] for r in d.rows}) == [85.0, 100.0] and sorted({r[2] for r in d.rows}) == [20.0, 60.0]
    with pytest.raises(BadInputError, match=r"^design.generator: has 2 words for 3 factors$"):
        designs.fractional_factorial(fs, "a b")


def test_composite_designs_counts_and_bounds():
    fs = [make_factor("supply", unit="%", low=85, high=100), make_factor("load", unit="%", low=0, high=60)]
    ccf = designs.central_composite(fs, face="ccf")
    assert len(ccf) == 4 + 4 + 2 and {r[0] for r in ccf.rows} == {85.0, 92.5, 100.0}
    # rotatable CCC: axial points at +-sqrt(2) beyond low/high: 92.5 + 1.414 * 7.5 = 103.1 % (inside 50-110 %)
    ccc = designs.central_composite(fs, face="ccc", alpha="rotatable")
    assert max(r[0] for r in ccc.rows) == pytest.approx(92.5 + np.sqrt(2) * 7.5)
    # ... but not for a parameter whose bounds are close: oil_viscosity_40C in [13, 16] cSt
    visc = make_factor("oil_viscosity_40C", unit="cSt", low=13.2, high=15.8)
    with pytest.raises(BadInputError, match=r"^design row \d+ \(ccd\), factor oil_viscosity_40C: level "
                                            r"1[23]\.\d+ cSt is outside the bounds"):
        designs.central_composite([visc, fs[0]], face="ccc", alpha="rotatable")
    bb = designs.box_behnken([*fs, make_factor("temperature", unit="degC", low=20, high=60)], center=1)
    assert len(bb) == 13 and np.all(np.abs(coded_matrix(bb)).sum(axis=1) <= 2)
    pb = designs.plackett_burman(fs)
    assert len(pb) == 4


def test_latin_hypercube_has_one_point_per_stratum_and_is_seeded():
    fs = [make_factor("supply", unit="%", low=85, high=100), make_factor("load", unit="%", low=0, high=60)]
    d = designs.latin_hypercube(fs, 16, np.random.default_rng(3))
    strata = np.floor(d.coded * 16).astype(int)
    for j in range(2):
        assert sorted(strata[:, j]) == list(range(16))
    again = designs.latin_hypercube(fs, 16, np.random.default_rng(3))
    other = designs.latin_hypercube(fs, 16, np.random.default_rng(4))
    assert again.rows == d.rows and other.rows != d.rows
    assert all(85 <= r[0] <= 100 and 0 <= r[1] <= 60 for r in d.rows)
    sob = designs.sobol_sequence(fs, 8, np.random.default_rng(0))
    hal = designs.halton_sequence(fs, 8, np.random.default_rng(0))
    assert len(sob) == len(hal) == 8


def test_saltelli_blocks():
    fs = [make_factor("supply", unit="%", low=85, high=100), make_factor("load", unit="%", low=0, high=60)]
    d = designs.saltelli(fs, 8, np.random.default_rng(0))
    u = d.coded
    A, B, AB1, AB2 = u[:8], u[8:16], u[16:24], u[24:32]
    assert len(d) == 32
    assert np.array_equal(AB1[:, 0], B[:, 0]) and np.array_equal(AB1[:, 1], A[:, 1])
    assert np.array_equal(AB2[:, 1], B[:, 1]) and np.array_equal(AB2[:, 0], A[:, 0])


def test_explicit_points_and_python_sweep():
    fs = [make_factor("supply", unit="%"), make_factor("load", unit="%")]
    d = designs.explicit_points(fs, [[85, 0], [100, 60]])
    sweep = make_sweep(d, ["f_HALeak", "pressure_gain"], options={"speed_threshold": "3 mm/s"})
    pts = sweep.points()
    assert pts[1]["x"] == {"supply": pytest.approx(1.0), "load": pytest.approx(0.6)}
    assert sweep.setup["options"] == {"speed_threshold": pytest.approx(3e-3)}
    with pytest.raises(BadInputError, match=r"^design.rows\[0\]: has 1 values for 2 factors$"):
        designs.explicit_points(fs, [[85]])
    with pytest.raises(BadInputError, match=r"^response f_HALeek: unknown response"):
        make_sweep(d, ["f_HALeek"])


GRID = """
name = "grid"
responses = ["f_HALeak"]
[[factor]]
name = "supply"
unit = "%"
levels = [85, 100]
[[factor]]
name = "leakage"
unit = "L/min"
levels = [0, 3]
[design]
type = "full-factorial"
"""


def test_the_bench_grid_example_is_48_points(tmp_path):
    from pathlib import Path

    sweep = load_sweep(Path(__file__).resolve().parents[1] / "examples" / "bench_grid.toml")
    assert len(sweep.design) == 48 and sweep.design.names == ("supply", "load", "leakage")
    assert sweep.responses[0] == "f_HALeak"
    path = tmp_path / "g.toml"
    path.write_text(GRID)
    assert len(load_sweep(path).design) == 4


@pytest.mark.parametrize(("change", "message"), [
    (("levle = [1]\n[design]", "[design]"), "key factor[1].levle: unknown key"),
    (('name = "leakage"', 'name = "leakeage"'), "factor[1] leakeage: 'leakeage' is an unknown factor"),
    (('levels = [85, 100]', 'levels = [85, 130]'),
     "factor[0] supply.levels[1]: level 130 % is outside the bounds of supply [50, 110] %"),
    (('unit = "L/min"', 'unit = "L/mn"'), "factor[1] leakage: unit 'L/mn' is not a known unit"),
    (('type = "full-factorial"', 'type = "lhs"\nn = 8'), "factor supply: a lhs design needs low and high"),
    (('type = "full-factorial"', 'type = "lhs"'), "design.n: a lhs design needs n (the number of points)"),
])
def test_bad_sweep_files_name_the_file_and_the_key(tmp_path, change, message):
    old, new = change
    text = GRID.replace("[design]", 'levle = [1]\n[design]', 1) if old.startswith("levle") else \
        GRID.replace(old, new)
    path = tmp_path / "bad.toml"
    path.write_text(textwrap.dedent(text))
    with pytest.raises(BadInputError) as err:
        load_sweep(path)
    assert str(err.value).startswith(f"{path}: {message}")
