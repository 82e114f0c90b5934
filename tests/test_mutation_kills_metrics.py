"""Edge cases and bad input of the Saxena et al. (2010) metrics that `make mutation` left unkilled (issue 23).

The 79 survivors of phm/metrics.py sat in the input checks (which error, with which text), the defaults, the
closed bounds, the rounding tolerance of t_lambda, the weights of CRA and the convergence centroid with t_P != 0.
Every expected number here is computed by hand in the comment next to it; every error is matched in full.
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from phm.metrics import (
    alpha_lambda,
    alpha_lambda_mass,
    convergence,
    cumulative_relative_accuracy,
    lambda_index,
    prognostic_horizon,
    relative_accuracy,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
# the hand case of test_phm_metrics: r* = 40, 30, 20, 10 at t = 0, 10, 20, 30; means 45, 27, 20, 9 (RA 0.875, 0.9,
# 1, 0.9)
from test_phm_metrics import EOL, RUL, T  # noqa: E402


def _raises(message: str):
    return pytest.raises(ValueError, match="^" + re.escape(message) + "$")


@pytest.mark.parametrize("t, rul, eol, message", [
    (np.zeros((2, 2)), np.ones(2), 9.0, "t: expected a non-empty 1-D array of prediction times, got shape (2, 2)"),
    ([], np.ones(0), 9.0, "t: expected a non-empty 1-D array of prediction times, got shape (0,)"),
    ([0.0, np.nan, 2.0], np.ones(3), 9.0, "t: prediction times must be finite and strictly increasing"),
    ([0.0, 1.0, 1.0], np.ones(3), 9.0, "t: prediction times must be finite and strictly increasing"),
    ([0.0, 1.0, 2.0], np.ones(2), 9.0, "rul: expected shape (3, m) (samples per prediction time), got (2,)"),
    ([0.0, 1.0, 2.0], np.ones((3, 0)), 9.0,
     "rul: expected shape (3, m) (samples per prediction time), got (3, 0)"),
    ([0.0, 1.0, 2.0], np.ones((3, 2, 2)), 9.0,
     "rul: expected shape (3, m) (samples per prediction time), got (3, 2, 2)"),
    ([0.0, 1.0, 2.0], [[1.0], [np.nan], [1.0]], 9.0, "rul: samples must not be NaN"),
    ([0.0, 1.0, 2.0], np.ones(3), np.inf, "t_eol: expected a finite end of life"),
    ([0.0, 1.0, 2.0], np.ones(3), np.nan, "t_eol: expected a finite end of life"),
    ([0.0, 1.0, 2.5], np.ones(3), 2.0, "t: every prediction time must be before t_eol = 2 (last is 2.5)"),
])
def test_every_input_check_names_its_argument(t, rul, eol, message):
    for metric in (relative_accuracy, cumulative_relative_accuracy, prognostic_horizon, alpha_lambda,
                   alpha_lambda_mass):
        with _raises(message):
            metric(t, rul, eol)


def test_a_single_prediction_and_infinite_samples_are_accepted():
    """One prediction at t = 0 with t_eol = 10: r* = 10; RUL 12 gives RA = 1 - 2/10 = 0.8 (1-D and 2-D rul
    alike); an infinite sample is a valid (useless) prediction: RA = -inf, its mass outside every band."""
    assert relative_accuracy([0.0], [12.0], 10.0) == pytest.approx(0.8, abs=1e-15)
    assert relative_accuracy([0.0], [[12.0]], 10.0) == pytest.approx(0.8, abs=1e-15)
    assert relative_accuracy([0.0], [[np.inf]], 10.0) == -np.inf
    np.testing.assert_array_equal(alpha_lambda_mass([0.0], [[9.0, np.inf]], 10.0), [0.5])


@pytest.mark.parametrize("kwargs, message", [
    ({"lam": -0.1}, "lam: expected a value in [0, 1], got -0.1"),
    ({"lam": 1.0000001}, "lam: expected a value in [0, 1], got 1.0000001"),
    ({"lam": float("nan")}, "lam: expected a value in [0, 1], got nan"),
    ({"alpha": 0.0}, "alpha: expected a value in (0, 1], got 0.0"),
    ({"alpha": 1.5}, "alpha: expected a value in (0, 1], got 1.5"),
    ({"beta": -0.5}, "beta: expected a value in [0, 1], got -0.5"),
    ({"beta": 2}, "beta: expected a value in [0, 1], got 2"),
])
def test_fractions_are_checked_with_their_names(kwargs, message):
    with _raises(message):
        alpha_lambda(T, RUL, EOL, **kwargs)


def test_fraction_limits_are_inclusive_where_stated():
    """lam and beta accept 0 and 1, alpha accepts 1 (a band as wide as r*, or t_eol)."""
    assert lambda_index(T, EOL, 0.0) == 0 and lambda_index(T, EOL, 1.0) == 3
    # alpha = 1, lam = 0: cone [0, 80] around r* = 40 holds all four samples
    assert alpha_lambda(T, RUL, EOL, alpha=1.0, lam=0.0, beta=1.0) is True
    # beta = 0: any mass will do, so the first prediction (t = 0) starts the horizon: 40 - 0
    assert prognostic_horizon(T, RUL, EOL, alpha=0.01, beta=0.0) == 40.0
    assert prognostic_horizon(T, RUL, EOL, alpha=1.0, beta=1.0) == 40.0


def test_lambda_index_rounding_tolerance_is_relative_and_tiny():
    """t_lambda = 0 + 0.19 * 40 = 7.6 lies between t = 0 and t = 10 -> index 0; 0.2499 * 40 = 9.996 -> 0;
    exactly 10 (lam = 0.25) -> 1; a t_lambda that rounds just below a prediction time still counts it:
    t = [0.1, 0.3], t_eol = 1.0, lam = 2/9 gives 0.1 + (2/9) 0.9 = 0.29999999999999999 (or 0.30000000000000004
    in floating point): index 1 either way."""
    assert lambda_index(T, EOL, 0.19) == 0
    assert lambda_index(T, EOL, 0.2499) == 0
    assert lambda_index(T, EOL, 0.25) == 1
    assert lambda_index(T, EOL, 0.7499999) == 2
    t_lam = 0.1 + (2.0 / 9.0) * (1.0 - 0.1)
    assert lambda_index([0.1, 0.3], 1.0, 2.0 / 9.0) == 1, t_lam
    # the tolerance is 1e-12 of t_eol - t_P (here 1e-9): a 1e-8 shortfall of t_lambda is not absorbed, 1e-10 is
    assert lambda_index([0.0, 1.0], 1e3, (1.0 - 1e-8) / 1e3) == 0
    assert lambda_index([0.0, 1.0], 1e3, (1.0 - 1e-10) / 1e3) == 1


def test_defaults_are_the_documented_ones():
    """relative_accuracy: lam 0.5 (t_lambda = 20: RA 1), mean; CRA: lam 1 (all four: 0.91875); horizon: alpha
    0.2, beta 0.5 (30, as the hand case); alpha_lambda: alpha 0.2, lam 0.5, beta 0.5 (cone [16, 24] at t = 20:
    all four -> True); alpha_lambda_mass: alpha 0.2 ([0.25, 0.75, 1, 0.5])."""
    assert relative_accuracy(T, RUL, EOL) == 1.0
    assert cumulative_relative_accuracy(T, RUL, EOL) == pytest.approx(0.91875, abs=1e-15)
    assert prognostic_horizon(T, RUL, EOL) == 30.0
    assert alpha_lambda(T, RUL, EOL) is True
    np.testing.assert_array_equal(alpha_lambda_mass(T, RUL, EOL), [0.25, 0.75, 1.0, 0.5])
    # the default statistic is the mean: at t = 10 the mean 27 (RA 0.9) and the median 26 (RA 26/30) differ
    assert relative_accuracy(T, RUL, EOL, lam=0.25) == pytest.approx(0.9, abs=1e-15)
    assert cumulative_relative_accuracy(T, RUL, EOL, lam=0.25) == pytest.approx((0.875 + 0.9) / 2, abs=1e-15)
    # median at t = 0: (40 + 50) / 2 = 45 = the mean; at t = 10: 26 -> RA 1 - 4/30; CRA median over two
    assert cumulative_relative_accuracy(T, RUL, EOL, lam=0.25, statistic="median") == pytest.approx(
        (0.875 + 1 - 4 / 30) / 2, abs=1e-15)
    with _raises("statistic: expected 'mean' or 'median', got 'Mean'"):
        cumulative_relative_accuracy(T, RUL, EOL, statistic="Mean")


def test_cra_weights_up_to_t_lambda_only():
    """lam = 0.5 keeps t = 0, 10, 20 (RA 0.875, 0.9, 1); weights 1, 3, 0 (the 4th, 100, is ignored):
    (0.875 + 2.7) / 4 = 0.89375."""
    w = np.array([1.0, 3.0, 0.0, 100.0])
    assert cumulative_relative_accuracy(T, RUL, EOL, lam=0.5, weights=w) == pytest.approx(0.89375, abs=1e-15)
    # only the weight after t_lambda is positive: no weight left
    message = "weights: expected finite non-negative weights with a positive sum up to t_lambda"
    with _raises(message):
        cumulative_relative_accuracy(T, RUL, EOL, lam=0.5, weights=[0.0, 0.0, 0.0, 1.0])
    with _raises(message):
        cumulative_relative_accuracy(T, RUL, EOL, weights=[1.0, -0.5, 1.0, 1.0])
    with _raises(message):
        cumulative_relative_accuracy(T, RUL, EOL, weights=[1.0, np.inf, 1.0, 1.0])
    with _raises("weights: expected shape (4,) (one per prediction time), got (4, 1)"):
        cumulative_relative_accuracy(T, RUL, EOL, weights=np.ones((4, 1)))


def test_bands_are_closed_and_the_mass_criterion_is_at_least():
    """One prediction at t = 0, t_eol = 10, alpha = 0.25: the alpha-lambda cone is [7.5, 12.5] (closed);
    samples 7.5, 12.5, 20, 0 put exactly half the mass inside. The horizon's band is r* +- alpha t_eol =
    [7.5, 12.5] as well here."""
    rul = [[7.5, 12.5, 20.0, 0.0]]
    assert alpha_lambda([0.0], rul, 10.0, alpha=0.25, lam=0.0, beta=0.5) is True
    assert alpha_lambda([0.0], rul, 10.0, alpha=0.25, lam=0.0, beta=0.51) is False
    np.testing.assert_array_equal(alpha_lambda_mass([0.0], rul, 10.0, alpha=0.25), [0.5])
    assert prognostic_horizon([0.0], rul, 10.0, alpha=0.25, beta=0.5) == 10.0
    assert prognostic_horizon([0.0], rul, 10.0, alpha=0.25, beta=0.51) == 0.0
    # the horizon band scales with t_eol, the alpha-lambda cone with r*(t): at t = 6 (r* = 4) with t_eol = 10,
    # alpha = 0.25: horizon band [1.5, 6.5], cone [3, 5]; a sample at 6 is in the first only
    assert prognostic_horizon([6.0], [[6.0]], 10.0, alpha=0.25, beta=1.0) == 4.0
    assert alpha_lambda([6.0], [[6.0]], 10.0, alpha=0.25, lam=0.0, beta=1.0) is False


@pytest.mark.parametrize("t, values, message", [
    ([1.0], [1.0], "t: expected at least two times, got shape (1,)"),
    (np.ones((2, 2)), np.ones((2, 2)), "t: expected at least two times, got shape (2, 2)"),
    ([0.0, np.inf], [1.0, 1.0], "t: times must be finite and strictly increasing"),
    ([0.0, 2.0, 2.0], [1.0, 1.0, 1.0], "t: times must be finite and strictly increasing"),
    ([0.0, 1.0, 2.0], [1.0, 1.0], "values: expected 3 finite values, one per time, got shape (2,)"),
    ([0.0, 1.0, 2.0], [1.0, np.nan, 1.0], "values: expected 3 finite values, one per time, got shape (3,)"),
    ([0.0, 1.0, 2.0], [0.0, 0.0, 5.0], "values: the metric curve has zero area, its centroid is undefined"),
])
def test_convergence_bad_input(t, values, message):
    with _raises(message):
        convergence(t, values)


def test_convergence_centroid_with_a_late_first_prediction():
    """t = 1, 3, 4 with M = 2, 1 (the last value carries no area): area 2*2 + 1*1 = 5;
    x_c = 0.5 ((9 - 1) 2 + (16 - 9) 1) / 5 = 2.3; y_c = 0.5 (2*4 + 1*1) / 5 = 0.9;
    C = hypot(2.3 - 1, 0.9) = sqrt(2.5). A negative metric (a signed error) is allowed: M = -2, -1 mirrors y_c."""
    assert convergence([1.0, 3.0, 4.0], [2.0, 1.0, 5.0]) == pytest.approx(math.sqrt(2.5), rel=1e-14)
    assert convergence([1.0, 3.0, 4.0], [-2.0, -1.0, 7.0]) == pytest.approx(math.sqrt(2.5), rel=1e-14)


@pytest.mark.parametrize("metric, kwargs, message", [
    (prognostic_horizon, {"alpha": 0.0}, "alpha: expected a value in (0, 1], got 0.0"),
    (prognostic_horizon, {"alpha": 1.5}, "alpha: expected a value in (0, 1], got 1.5"),
    (prognostic_horizon, {"beta": 1.5}, "beta: expected a value in [0, 1], got 1.5"),
    (alpha_lambda_mass, {"alpha": 0.0}, "alpha: expected a value in (0, 1], got 0.0"),
    (alpha_lambda_mass, {"alpha": -1.0}, "alpha: expected a value in (0, 1], got -1.0"),
    (alpha_lambda, {"alpha": 0.0}, "alpha: expected a value in (0, 1], got 0.0"),
    (relative_accuracy, {"lam": 2.0}, "lam: expected a value in [0, 1], got 2.0"),
    (cumulative_relative_accuracy, {"lam": -1.0}, "lam: expected a value in [0, 1], got -1.0"),
])
def test_every_metric_checks_its_own_fractions(metric, kwargs, message):
    """Second mutation run: the horizon's and the mass curve's alpha / beta checks (name and open/closed zero)
    were reached only through alpha_lambda before."""
    with _raises(message):
        metric(T, RUL, EOL, **kwargs)


def test_cra_weights_below_one_are_valid():
    """The weights' sum must be positive, not above 1: weights 0.1 .. 0.4 (sum 1.0) and 0.01 .. 0.04 give the
    same CRA as 1 .. 4 (0.9275, the hand case of test_phm_metrics)."""
    for scale in (1.0, 0.1, 0.01):
        w = scale * np.array([1.0, 2.0, 3.0, 4.0])
        assert cumulative_relative_accuracy(T, RUL, EOL, weights=w) == pytest.approx(0.9275, abs=1e-15)


def test_lambda_index_measures_from_the_first_prediction():
    """t_P = 10, t_eol = 50: t_lambda = 10 + 0.4 (50 - 10) = 26 -> the prediction at 20 (index 1), not
    10 + 0.4 (50 + 10) = 34; the rounding tolerance is 1e-12 (t_eol - t_P), here 1e-12 with t_P = 1000 and
    t_eol = 1001: a t_lambda 1e-10 short of the prediction at 1000.5 does not reach it."""
    assert lambda_index([10.0, 20.0, 30.0], 50.0, 0.4) == 1
    assert lambda_index([1000.0, 1000.5], 1001.0, 0.5 - 1e-10) == 0
    assert relative_accuracy([10.0, 20.0, 30.0], [40.0, 25.0, 20.0], 50.0, lam=0.4) == pytest.approx(
        1 - abs(30.0 - 25.0) / 30.0, abs=1e-15)


def test_a_prediction_exactly_at_t_lambda_plus_the_tolerance_counts():
    """t_eol - t_P = 1e12 makes the tolerance exactly 1.0 and t_lambda = 4e-12 * 1e12 = 4.0, so t_lambda plus
    the tolerance is exactly the prediction time 5.0: "at or before" includes it (index 1, not 0)."""
    assert lambda_index([0.0, 5.0, 10.0], 1e12, 4e-12) == 1
