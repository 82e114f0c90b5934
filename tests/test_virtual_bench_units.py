"""Units under test, truth files and the campaign plan of the virtual bench (no simulation needed)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bench_data.errors import BadInputError
from workbench.model.parameters import ParameterSet
from workbench.virtual_bench.campaign import plan_campaign
from workbench.virtual_bench.rig import LPM
from workbench.virtual_bench.units import (
    TRUTH_FILE,
    draw_unit,
    load_unit,
    parameter_values,
    read_truth,
    resolve_unit,
    write_truth,
)

N_DRAWS = 400


@pytest.fixture(scope="module")
def draws() -> np.ndarray:
    """Parameter vectors of N_DRAWS units drawn with seeds 0..N_DRAWS-1."""
    return np.array([draw_unit(seed).params.values for seed in range(N_DRAWS)])


def test_drawn_units_follow_the_production_tolerances(draws):
    nominal = ParameterSet.nominal()
    for i, par in enumerate(nominal):
        column = draws[:, i]
        assert np.all((column >= par.lower) & (column <= par.upper)), par.name
        if par.sigma == 0:
            assert np.all(column == par.value), f"{par.name} has no tolerance but was drawn"
            continue
        if min(par.value - par.lower, par.upper - par.value) < 4 * par.sigma:
            continue  # clipped at a bound: the moments are those of a truncated normal
        # sampling errors of a normal sample of 400: mean sigma/20, std sigma/sqrt(800); 4.5-sigma bands
        # over ~100 parameters keep the chance of a false alarm below 1e-3
        assert abs(column.mean() - par.value) < 4.5 * par.sigma / np.sqrt(N_DRAWS), par.name
        assert abs(column.std(ddof=1) / par.sigma - 1) < 4.5 / np.sqrt(2 * N_DRAWS), par.name


def test_the_same_seed_gives_the_same_unit_and_another_seed_another():
    a, b, c = draw_unit(7), draw_unit(7), draw_unit(8)
    np.testing.assert_array_equal(a.params.values, b.params.values)
    assert a.serial_number == "VB-000007" and c.serial_number == "VB-000008"
    nominal = ParameterSet.nominal()
    toleranced = np.array([p.sigma > 0 for p in nominal])
    assert np.all(a.params.values[toleranced] != c.params.values[toleranced])
    sigma = np.array([p.sigma for p in nominal])
    deviation = np.abs(c.params.values - nominal.values)[toleranced] / sigma[toleranced]
    assert deviation.max() < 5.0  # within tolerance: no parameter beyond 5 sigma


def test_truth_file_maps_table_names_to_si_values(tmp_path):
    unit = draw_unit(3)
    path = write_truth(unit.params, tmp_path)
    assert path.name == TRUTH_FILE
    data = json.loads(path.read_text())
    assert list(data) == sorted(ParameterSet.nominal().names)
    assert data["piston_area_extend"] == unit.params["piston_area_extend"]  # SI, exact
    assert read_truth(tmp_path) == parameter_values(unit.params)


def test_a_unit_read_from_toml_keeps_its_values(tmp_path):
    unit = draw_unit(5)
    toml = tmp_path / "SN-1234.toml"
    unit.params.to_toml(toml)
    again = load_unit(toml)
    assert again.serial_number == "SN-1234" and again.seed is None
    np.testing.assert_allclose(again.params.values, unit.params.values, rtol=1e-14)
    assert resolve_unit(str(toml)).serial_number == "SN-1234"
    assert resolve_unit("12").serial_number == "VB-000012"


def test_bad_unit_specs_are_one_line_errors(tmp_path):
    with pytest.raises(BadInputError, match=r"^unit: 'abc' is neither a seed"):
        resolve_unit("abc")
    with pytest.raises(BadInputError, match="no such unit file"):
        resolve_unit(str(tmp_path / "missing.toml"))
    with pytest.raises(BadInputError, match="non-negative whole number"):
        draw_unit(-1)


def test_campaign_plan_crosses_pressures_and_loads_then_leakages_at_the_leakage_load():
    runs = plan_campaign([0.85, 0.9, 0.95, 1.0], [0.0, 0.3, 0.6], [0.0, 1 * LPM, 2 * LPM, 3 * LPM], 30.0)
    assert len(runs) == 4 * 3 + 4 * 3
    healthy, leaky = runs[:12], runs[12:]
    assert all(r.leakage == 0 for r in healthy)
    assert {(r.supply_fraction, r.load_fraction) for r in healthy} == {
        (p, f) for p in (0.85, 0.9, 0.95, 1.0) for f in (0.0, 0.3, 0.6)}
    assert all(r.load_fraction == 0.3 and r.leakage > 0 for r in leaky)
    assert runs[12].test_id == "s085_l30_q1p00"
    assert len({r.test_id for r in runs}) == len(runs)


def test_campaign_plan_rejects_bad_settings_with_the_flag():
    with pytest.raises(BadInputError, match=r"^pressures: 40 % is outside 50-110 %"):
        plan_campaign([0.4], [0.0], [0.0], 30.0)
    with pytest.raises(BadInputError, match=r"^loads: 120 % is outside"):
        plan_campaign([1.0], [1.2], [0.0], 30.0)
    with pytest.raises(BadInputError, match=r"^leakages: leakages must be finite and not negative"):
        plan_campaign([1.0], [0.0], [-1e-5], 30.0)
    with pytest.raises(BadInputError, match="planned twice"):
        plan_campaign([1.0, 1.0], [0.0], [0.0], 30.0)
    with pytest.raises(BadInputError, match=r"^leakage_load: injected-leakage runs need a load"):
        plan_campaign([1.0], [0.0], [1 * LPM], 30.0, leakage_load=0.0)


def test_nothing_in_identification_reads_the_truth_files():
    from pathlib import Path

    import identification

    package = Path(identification.__file__).parent
    for source in package.rglob("*.py"):
        text = source.read_text(encoding="utf-8")
        for needle in ("truth.json", "truth_bench.json", "TRUTH_FILE", "read_truth", "virtual_bench.units"):
            assert needle not in text, f"{source} mentions {needle}: calibration must not see the truth"
