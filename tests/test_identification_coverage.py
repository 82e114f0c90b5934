"""The coverage study of benchmarks/bench_coverage.py, reduced: its draws, its bookkeeping by hand, and two hidden
toy units (a skewed draw, and a bench measured through an unmodelled sensor lag) whose 95 % posterior intervals
must hold their truths. Seeds 9000+: units used nowhere else (the benchmark's start at 5000)."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.bench_coverage import UnitScore, score_unit, standard_draws, summarise, units


@pytest.mark.parametrize(("distribution", "skew"), [("normal", 0.0), ("uniform", 0.0), ("skewed", np.sqrt(2.0))])
def test_the_tolerance_draws_have_the_prior_s_spread_and_their_own_shape(distribution, skew):
    x = standard_draws(distribution, 1_000_000, np.random.default_rng(1))
    assert np.mean(x) == pytest.approx(0.0, abs=0.01)
    assert np.var(x) == pytest.approx(1.0, abs=0.01)
    assert np.mean(x**3) == pytest.approx(skew, abs=0.03)
    if distribution == "uniform":
        assert np.max(np.abs(x)) <= np.sqrt(3.0)


def test_the_summary_counts_coverage_classes_and_errors_as_by_hand():
    def score(covered, ratio, det, gap):
        return UnitScore("u", dict(zip("ab", covered, strict=True)), dict(zip("ab", ratio, strict=True)),
                         dict(zip("ab", det, strict=True)), gap, 2 * gap, True, 99.0, 95.0, 1.0)

    s = summarise([score((True, False), (0.2, 1.0), ("determined", "not determined"), 0.1),
                   score((True, True), (0.4, 0.8), ("determined", "partly determined"), -0.3)])
    assert s["coverage"] == {"a": 1.0, "b": 0.5}
    assert s["overall"] == 0.75
    assert s["std_ratio"] == pytest.approx({"a": 0.3, "b": 0.9})
    assert s["classes"]["b"] == {"determined": 0, "partly determined": 1, "not determined": 1}
    assert s["gap_error_um"].tolist() == [0.1, -0.3]


def test_the_study_spreads_its_units_over_the_groups_and_never_reuses_a_seed():
    every = units()
    assert len(every) >= 20 and len({u[2] for u in every}) == len(every)
    assert {u[1] for u in every} == {"normal", "uniform", "skewed"} and any(u[3] for u in every)
    few = units(4)
    assert len(few) == 4 and few[0] == every[0] and few[-1] == every[-1]


@pytest.mark.parametrize(("distribution", "seed", "variant"), [("skewed", 9000, False), ("normal", 9010, True)])
def test_hidden_units_lie_within_their_posterior_intervals(distribution, seed, variant):
    """Ten intervals per unit: at most one may miss (at 95 % each, all ten cover with probability 0.6, at least
    nine with 0.91); the seal gap's and the leakage's intervals hold the truth."""
    s = score_unit(distribution, distribution, seed, variant)
    assert sum(s.covered.values()) >= 9, s
    assert s.covered["leak_gap"] and s.leak_ci_covered
    assert s.determination["leak_gap"] == "determined"
    assert abs(s.gap_error_um) < 1.5  # well inside one production tolerance (1.5 um)
