"""The shipped reference campaign (`bench_data/reference/`): complete, valid, within its size, physically sound.

Regenerating it is measured in `benchmarks/bench_campaign.py` (which also checks the bytes come out the same).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_virtual_bench_campaign import check_leakage_reading, check_load_held, check_supply_fraction

from bench_data.checksums import sha256_file
from bench_data.io import read_run
from workbench.virtual_bench.campaign import BENCH_TRUTH_FILE, MANIFEST_FILE, read_manifest
from workbench.virtual_bench.make_reference import REFERENCE_DIR, SETTINGS, SIZE_LIMIT, UNIT_SEED, readme_text
from workbench.virtual_bench.rig import LPM
from workbench.virtual_bench.units import TRUTH_FILE, draw_unit, parameter_values, read_truth


@pytest.fixture(scope="module")
def manifest():
    return read_manifest(REFERENCE_DIR)


@pytest.fixture(scope="module")
def runs(manifest):
    return [read_run(REFERENCE_DIR / entry["file"]) for entry in manifest["runs"]]  # read_run validates


def test_reference_holds_the_seed_grid_and_stays_under_5_mb(manifest):
    files = [p for p in REFERENCE_DIR.iterdir() if p.is_file()]
    assert sum(p.stat().st_size for p in files) <= SIZE_LIMIT
    assert {p.name for p in files} == {e["file"] for e in manifest["runs"]} | {
        MANIFEST_FILE, TRUTH_FILE, BENCH_TRUTH_FILE, "README.md"}
    settings = {(e["supply_fraction"], e["load_fraction"], e["leakage_setting_lpm"]) for e in manifest["runs"]}
    healthy = {(p, f, 0.0) for p in SETTINGS["pressures"] for f in SETTINGS["loads"]}
    leaky = {(p, 0.3, q / LPM) for p in SETTINGS["leakage_pressures"] for q in SETTINGS["leakages"]}
    assert settings == healthy | leaky
    for entry in manifest["runs"]:
        assert sha256_file(REFERENCE_DIR / entry["file"]) == entry["sha256"], entry["file"]


def test_reference_truth_is_the_drawn_unit(manifest):
    assert manifest["unit"]["seed"] == UNIT_SEED
    assert read_truth(REFERENCE_DIR) == parameter_values(draw_unit(UNIT_SEED).params)


def test_reference_runs_are_physically_sound(runs):
    for run in runs:
        assert run.duration == pytest.approx(SETTINGS["duration"], abs=2 / run.sample_rate)
        check_supply_fraction(run)
        check_load_held(run)
        check_leakage_reading(run)
        assert np.all(np.isfinite(np.column_stack(list(run.channels.values()))))


def test_reference_readme_is_the_generated_one(manifest):
    from workbench.virtual_bench.campaign import Campaign, RunRecord

    records = tuple(RunRecord(**entry) for entry in manifest["runs"])
    campaign = Campaign(REFERENCE_DIR, manifest["unit"], manifest["seed"], records, 0.0)
    assert (REFERENCE_DIR / "README.md").read_text() == readme_text(campaign)
