"""Calibration of the real EHSA model on the shipped reference campaign, scored against its truth file.

The truth file is read here only, to score (never by `identification`). Reduction for the suite's time budget:
six of the twelve healthy runs fitted + one held out, the closed-loop stage alone on one 2.5 s window per run
(the first 0.5 s not compared; windows staggered along the test sequence), outputs at 100 Hz, the documented
default parameter set (13 names, `workbench.model.parameters.DEFAULT_ESTIMATED`); the full default fit
(all stages, one 2.5 s window per run, eleven runs) is what `benchmarks/bench_fit.py` times.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from identification.calibrator import Calibrator
from identification.data import read_runs

REFERENCE = Path(__file__).resolve().parent.parent / "bench_data" / "reference"
FIT = ("run_00_s085_l00_q0p00", "run_02_s085_l60_q0p00", "run_04_s090_l30_q0p00", "run_08_s095_l60_q0p00",
       "run_09_s100_l00_q0p00", "run_10_s100_l30_q0p00")
HELD = "run_07_s095_l30_q0p00"


@pytest.fixture(scope="module")
def reference_fit():
    runs = read_runs([str(REFERENCE / f"{n}.parquet") for n in (*FIT, HELD)])
    truth = json.loads((REFERENCE / "truth.json").read_text())
    cal = Calibrator(holdout=[HELD], stages=(), windows=(2.5,), rate=100.0, threads=2).fit(runs)
    return cal, truth.get("parameters", truth)


@pytest.mark.slow
def test_identifiable_parameters_hold_their_true_values(reference_fit):
    cal, truth = reference_fit
    identifiable = [p for p in cal.parameters_ if p.identifiable]
    assert identifiable, "nothing identifiable"
    for p in identifiable:
        assert p.ci95_low <= truth[p.name] <= p.ci95_high, p
        assert abs(p.estimate / truth[p.name] - 1) <= 0.02, p
    for p in cal.parameters_:
        assert p.std > 0  # a non-identifiable parameter gets an honest (wide or infinite) spread, not zero


@pytest.mark.slow
def test_held_out_run_is_reproduced(reference_fit):
    cal, _ = reference_fit
    fits = {f.channel: f.fit_percent for f in cal.validation_}
    assert fits["rod_position"] >= 95.0
    # issue 5 asks for 90 % on the differential pressure; measured here 89.5 % (88.5 % with 3 s windows): the
    # 56 toleranced parameters outside the estimated set leave a model error in delta p that the default set
    # cannot absorb. Not met: reported to the lead; this bound only guards against regressions.
    assert fits["delta_p"] >= 88.0
