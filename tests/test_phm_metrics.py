"""Saxena et al. (2010) metrics on the RUL: hand-computed cases, and NASA ProgPy where the definitions coincide."""

from __future__ import annotations

import math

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

# Hand case: predictions at t = 0, 10, 20, 30, true end of life 40, so r* = 40, 30, 20, 10.
T = np.array([0.0, 10.0, 20.0, 30.0])
EOL = 40.0
RUL = np.array([
    [30.0, 40.0, 50.0, 60.0],  # mean 45: RA = 1 - 5/40 = 0.875
    [20.0, 24.0, 28.0, 36.0],  # mean 27: RA = 1 - 3/30 = 0.9; median 26: RA = 1 - 4/30
    [16.0, 19.0, 21.0, 24.0],  # mean 20: RA = 1
    [6.0, 8.0, 9.0, 13.0],     # mean 9:  RA = 1 - 1/10 = 0.9
])


def test_relative_accuracy_hand_case():
    assert relative_accuracy(T, RUL, EOL, lam=0.5) == 1.0  # t_lambda = 20, a prediction exactly there
    assert relative_accuracy(T, RUL, EOL, lam=0.3) == pytest.approx(0.9, abs=1e-15)  # t_lambda = 12 -> t = 10
    assert relative_accuracy(T, RUL, EOL, lam=0.3, statistic="median") == pytest.approx(1 - 4 / 30, abs=1e-15)
    assert relative_accuracy(T, RUL, EOL, lam=0.0) == 0.875
    assert relative_accuracy(T, RUL, EOL, lam=1.0) == pytest.approx(0.9, abs=1e-15)  # last prediction, t = 30
    # a point prediction per time (1-D rul) and an error beyond r* (RA < 0)
    assert relative_accuracy(T, np.array([100.0, 30, 20, 10]), EOL, lam=0.0) == -0.5
    assert [lambda_index(T, EOL, lam) for lam in (0, 0.25, 0.2499, 0.5, 0.74, 0.75, 1)] == [0, 1, 0, 2, 2, 3, 3]


def test_cumulative_relative_accuracy_hand_case():
    ra = np.array([0.875, 0.9, 1.0, 0.9])
    assert cumulative_relative_accuracy(T, RUL, EOL) == pytest.approx(ra.mean(), abs=1e-15)  # 0.91875
    assert cumulative_relative_accuracy(T, RUL, EOL, lam=0.5) == pytest.approx(0.925, abs=1e-15)
    w = np.array([1.0, 2.0, 3.0, 4.0])
    assert cumulative_relative_accuracy(T, RUL, EOL, weights=w) == pytest.approx(0.9275, abs=1e-15)
    assert cumulative_relative_accuracy(T, RUL, EOL, lam=0.0) == 0.875


def test_prognostic_horizon_hand_case():
    # alpha = 0.2: band r*(t_i) +- 8. t = 0: [32, 48] holds 1 of 4; t = 10: [22, 38] holds 3 of 4
    assert prognostic_horizon(T, RUL, EOL, alpha=0.2, beta=0.5) == 30.0
    # beta = 0.8: t = 10 (0.75) fails, t = 20: [12, 28] holds all four
    assert prognostic_horizon(T, RUL, EOL, alpha=0.2, beta=0.8) == 20.0
    # alpha = 0.05 (band +-2) never holds all samples: no horizon
    assert prognostic_horizon(T, RUL, EOL, alpha=0.05, beta=1.0) == 0.0
    # alpha = 0.05, beta = 0.5: t = 20: [18, 22] holds 19 and 21
    assert prognostic_horizon(T, RUL, EOL, alpha=0.05, beta=0.5) == 20.0


def test_alpha_lambda_hand_case():
    # lambda = 0.5 -> t = 20, r* = 20: the cone [16, 24] holds all four (16 and 24 on its closed edges)
    assert alpha_lambda(T, RUL, EOL, alpha=0.2, lam=0.5, beta=1.0) is True
    # alpha = 0.1: [18, 22] holds 19 and 21 -> mass 0.5
    assert alpha_lambda(T, RUL, EOL, alpha=0.1, lam=0.5, beta=0.5) is True
    assert alpha_lambda(T, RUL, EOL, alpha=0.1, lam=0.5, beta=0.6) is False
    # lambda = 0: r* = 40, cone [32, 48] holds only 40
    assert alpha_lambda(T, RUL, EOL, alpha=0.2, lam=0.0, beta=0.5) is False
    np.testing.assert_array_equal(alpha_lambda_mass(T, RUL, EOL, alpha=0.2), [0.25, 0.75, 1.0, 0.5])


def test_convergence_hand_case():
    # M = 4, 3, 0 on [0, 10), [10, 20), [20, 30): area 70, x_c = 0.5 (100*4 + 300*3) / 70 = 65/7,
    # y_c = 0.5 (10*16 + 10*9) / 70 = 25/14
    got = convergence(T, np.array([4.0, 3.0, 0.0, 1.0]))
    assert got == pytest.approx(math.sqrt(17525) / 14, rel=1e-14)
    # a constant metric c over [t_P, t_P + L]: centroid (t_P + L/2, c/2)
    assert convergence(np.array([5.0, 25.0]), np.array([6.0, 99.0])) == pytest.approx(math.hypot(10, 3), rel=1e-14)
    # an error falling fast converges better (smaller) than one falling late
    fast = convergence(T, np.array([4.0, 1.0, 0.5, 0.0]))
    slow = convergence(T, np.array([4.0, 4.0, 3.5, 0.0]))
    assert fast < slow


def test_metrics_bad_input():
    with pytest.raises(ValueError, match=r"^t: every prediction time must be before t_eol = 30 \(last is 30\)$"):
        relative_accuracy(T, RUL, 30.0)
    with pytest.raises(ValueError, match=r"^rul: expected shape \(4, m\) \(samples per prediction time\), "
                                         r"got \(3, 4\)$"):
        prognostic_horizon(T, RUL[:3], EOL)
    with pytest.raises(ValueError, match=r"^t: prediction times must be finite and strictly increasing$"):
        alpha_lambda(T[::-1], RUL, EOL)
    with pytest.raises(ValueError, match=r"^lam: expected a value in \[0, 1\], got 1.5$"):
        relative_accuracy(T, RUL, EOL, lam=1.5)
    with pytest.raises(ValueError, match=r"^alpha: expected a value in \(0, 1\], got 0$"):
        alpha_lambda(T, RUL, EOL, alpha=0)
    with pytest.raises(ValueError, match=r"^statistic: expected 'mean' or 'median', got 'mode'$"):
        relative_accuracy(T, RUL, EOL, statistic="mode")
    with pytest.raises(ValueError, match=r"^weights: expected shape \(4,\) \(one per prediction time\), "
                                         r"got \(2,\)$"):
        cumulative_relative_accuracy(T, RUL, EOL, weights=np.ones(2))
    with pytest.raises(ValueError, match=r"^values: the metric curve has zero area, its centroid is undefined$"):
        convergence(T, np.zeros(4))


# -- NASA ProgPy, where the definitions coincide -----------------------------------------------------------------

def _profile(t, rul):
    from progpy.predictors import ToEPredictionProfile
    from progpy.uncertain_data import UnweightedSamples

    profile = ToEPredictionProfile()
    for ti, samples in zip(t, rul, strict=True):
        profile.add_prediction(float(ti), UnweightedSamples([{"EOL": float(ti + r)} for r in samples]))
    return profile


def _random_cases(n_cases=12):
    """Predictions every 5 h from 0 to 95 h, end of life 100 h, RUL samples with a bias and a spread that vary."""
    rng = np.random.default_rng(42)
    t = np.arange(0.0, 100.0, 5.0)
    for _ in range(n_cases):
        bias, spread = rng.uniform(-0.3, 0.3), rng.uniform(0.02, 0.4)
        true = 100.0 - t
        yield t, true[:, None] * (1 + bias + spread * rng.standard_normal((t.size, 200))) + 3 * rng.random()


def test_alpha_lambda_agrees_with_progpy():
    pytest.importorskip("progpy")
    from progpy.metrics import alpha_lambda as pp_alpha_lambda

    outcomes = []
    for t, rul in _random_cases():
        profile = _profile(t, rul)
        for alpha, lam, beta in ((0.2, 0.5, 0.5), (0.1, 0.25, 0.3), (0.3, 0.75, 0.8)):
            # coincide when a prediction is made exactly at t_lambda (here 50, 25, 75 h): ProgPy scores the first
            # prediction at or after its lambda_value (an absolute time), this the last one at or before t_lambda
            t_lam = t[0] + lam * (100.0 - t[0])
            ours = alpha_lambda(t, rul, 100.0, alpha=alpha, lam=lam, beta=beta)
            theirs = pp_alpha_lambda(profile, {"EOL": 100.0}, t_lam, alpha, beta)["EOL"]
            assert ours == theirs
            outcomes.append(ours)
    assert any(outcomes) and not all(outcomes)  # both verdicts occur among the cases


def test_prognostic_horizon_agrees_with_progpy():
    pytest.importorskip("progpy")
    from progpy.metrics import prognostic_horizon as pp_prognostic_horizon

    horizons = []
    t0 = np.arange(0.0, 100.0, 5.0)
    always_late = (100.0 - t0)[:, None] + 30.0 + np.random.default_rng(1).random((t0.size, 50))
    for t, rul in [*_random_cases(), (t0, always_late)]:
        profile = _profile(t, rul)
        for alpha, beta in ((0.2, 0.5), (0.05, 0.5), (0.1, 0.9)):
            def criterion(tte, gt, alpha=alpha, beta=beta):
                return {k: tte.percentage_in_bounds([gt[k] - alpha * 100.0, gt[k] + alpha * 100.0])[k] >= beta
                        for k in gt}

            ours = prognostic_horizon(t, rul, 100.0, alpha=alpha, beta=beta)
            theirs = pp_prognostic_horizon(profile, criterion, {"EOL": 100.0})["EOL"]
            assert ours == (0.0 if theirs is None else theirs)  # ProgPy: None when never met
            horizons.append(ours)
    assert 0.0 in horizons and max(horizons) == 100.0 and len(set(horizons)) > 3


def test_relative_accuracy_differs_from_progpy_by_the_denominator():
    """ProgPy's RA is on the time of event: its error is divided by t_eol instead of by r*(t_lambda)."""
    pytest.importorskip("progpy")
    for t, rul in _random_cases(4):
        profile = _profile(t, rul)
        i = lambda_index(t, 100.0, 0.5)
        ours = relative_accuracy(t, rul, 100.0, lam=0.5)
        theirs = profile[t[i]].relative_accuracy({"EOL": 100.0})["EOL"]
        assert (1 - theirs) * 100.0 == pytest.approx((1 - ours) * (100.0 - t[i]), rel=1e-9)
        assert theirs > ours or ours == 1.0  # the same error weighs less against the whole life
