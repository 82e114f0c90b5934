"""Calibration of the real EHSA model on virtual-bench campaigns, scored against their truth files.

Two units: the shipped reference campaign, and a second unit drawn here with another seed (nothing in the
estimator or its defaults was chosen with it), on the same bench grid. The truth files are read here only, to
score (never by `identification`).

Reduction for the suite's time budget: six healthy runs fitted and one held out, the closed-loop stage alone on
one 2.5 s window per run (the first 0.5 s not compared; windows staggered along the test sequence), outputs at
100 Hz, the documented default parameter set (`workbench.model.parameters.DEFAULT_ESTIMATED`). The full default
fit (all stages, all healthy runs) is what `benchmarks/bench_fit.py` times.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from identification.calibrator import Calibrator, WindowSpec
from identification.data import read_runs

REFERENCE = Path(__file__).resolve().parent.parent / "bench_data" / "reference"
#: (supply fraction, load fraction) of the fitted runs and of the held-out one
FIT = ((0.85, 0.0), (0.85, 0.6), (0.90, 0.3), (0.95, 0.6), (1.00, 0.0), (1.00, 0.3))
HELD = (0.95, 0.3)
SECOND_UNIT_SEED = 7


def _campaign_runs(folder: Path) -> list:
    by_setting = {}
    for run in read_runs([str(p) for p in sorted(folder.glob("run_*.parquet"))]):
        if not float(run.metadata.get("leakage_setting") or 0.0):
            md = run.metadata
            by_setting[(round(float(md["supply_fraction"]), 2), round(float(md["load_fraction"]), 2))] = run
    return [by_setting[k] for k in (*FIT, HELD)]


@pytest.fixture(scope="module", params=["reference", "second unit"])
def unit_fit(request, tmp_path_factory):
    if request.param == "reference":
        folder = REFERENCE
    else:
        from workbench.virtual_bench.campaign import generate_campaign
        from workbench.virtual_bench.make_reference import CONFIG, SETTINGS
        from workbench.virtual_bench.units import draw_unit

        folder = tmp_path_factory.mktemp("unit2") / "campaign"
        generate_campaign(draw_unit(SECOND_UNIT_SEED), folder, pressures=(0.85, 0.90, 0.95, 1.00),
                          loads=(0.0, 0.3, 0.6), leakages=(), duration=SETTINGS["duration"], seed=1, workers=2,
                          config=CONFIG)
    runs = _campaign_runs(folder)
    truth = json.loads((folder / "truth.json").read_text())
    cal = Calibrator(holdout=[runs[-1].name], stages=(), window=WindowSpec(lengths_s=(2.5,), rate_hz=100.0),
                     threads=2).fit(runs)
    return cal, truth.get("parameters", truth)


@pytest.mark.slow
def test_every_estimate_and_interval_is_reported_and_holds_the_truth(unit_fit):
    """Every parameter has an estimate, a finite posterior interval and a classification; the truth lies within
    three posterior std of every estimate and inside the 95 % interval of all but at most two of the ten (per
    parameter 95 %: all ten cover with probability 0.6 only); the runs determine some of them."""
    cal, truth = unit_fit
    outside = 0
    for p in cal.parameters_:
        assert 0 < p.std < float("inf") and p.ci95_low < p.estimate < p.ci95_high, p
        assert abs(p.estimate - truth[p.name]) <= 3.0 * p.std, p
        outside += not p.ci95_low <= truth[p.name] <= p.ci95_high
    assert outside <= 2
    assert sum(p.determination == "determined" for p in cal.parameters_) >= 3


@pytest.mark.slow
def test_held_out_run_is_reproduced(unit_fit):
    cal, _ = unit_fit
    fits = {f.channel: f.fit_percent for f in cal.validation_}
    assert fits["rod_position"] >= 95.0
    assert fits["delta_p"] >= 90.0
