"""`phm.detection.BaselineDetector`: thresholds, running distributions, Eq. 8 and alarms on hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone

from bench_data.errors import BadInputError
from phm.detection import BaselineDetector

BASELINE = np.arange(100.0)[:, None]  # 0, 1, ..., 99: numpy's linear 95th percentile is 94.05, the 5th 4.95


def _flights(counts_above: list[int], per_flight: int = 20, high: float = 200.0, low: float = 10.0):
    """Windows of consecutive flights: flight k has counts_above[k] windows at `high`, the rest at `low`."""
    values, flights = [], []
    for k, m in enumerate(counts_above):
        values += [high] * m + [low] * (per_flight - m)
        flights += [k] * per_flight
    return np.array(values)[:, None], np.array(flights)


def test_thresholds_are_the_baseline_quantiles():
    det = BaselineDetector().fit(BASELINE)
    assert det.threshold_ == pytest.approx([94.05], abs=1e-12)
    assert det.lower_threshold_ == pytest.approx([4.95], abs=1e-12)
    assert det.median_ == pytest.approx([49.5], abs=1e-12)
    assert det.groups_ is None and det.directions_ == ["upper"]
    det90 = BaselineDetector(quantile=0.9).fit(BASELINE)
    assert det90.threshold_ == pytest.approx([89.1], abs=1e-12)


def test_confidence_is_the_fraction_of_the_running_distribution_above_the_threshold():
    X, flights = _flights([0, 18, 19, 20, 18])
    det = BaselineDetector(running_window=1).fit(BASELINE)
    out = det.detect(X, flights)
    np.testing.assert_array_equal(out.flight, [0, 1, 2, 3, 4])
    np.testing.assert_allclose(out.confidence[:, 0], [0.0, 0.9, 0.95, 1.0, 0.9], atol=1e-15)
    np.testing.assert_array_equal(out.alarm[:, 0], [False, False, True, True, False])
    # per-flight feature vector: the flight's median window (18 of 20 at 200 -> 200; 0 of 20 -> 10)
    np.testing.assert_allclose(out.features[:, 0], [10.0, 200.0, 200.0, 200.0, 200.0])


def test_a_longer_running_window_pools_flights():
    X, flights = _flights([0, 18, 19, 20, 18])
    out = BaselineDetector(running_window=2).fit(BASELINE).detect(X, flights)
    # (0+0)/20 at flight 0 (history start: one flight only), (0+18)/40, (18+19)/40, (19+20)/40, (20+18)/40
    np.testing.assert_allclose(out.confidence[:, 0], [0.0, 0.45, 0.925, 0.975, 0.95], atol=1e-15)
    np.testing.assert_array_equal(out.alarm[:, 0], [False, False, False, True, True])


def test_running_window_in_windows():
    X, flights = _flights([0, 18, 20], per_flight=20)  # flight 1: 18 high then 2 low, flight 2: 20 high
    out = BaselineDetector(running_window=10, running_unit="windows").fit(BASELINE).detect(X, flights)
    # last 10 windows at the end of flight 0: all low; of flight 1: 8 high, 2 low; of flight 2: all high
    np.testing.assert_allclose(out.confidence[:, 0], [0.0, 0.8, 1.0], atol=1e-15)
    np.testing.assert_array_equal(out.alarm[:, 0], [False, False, True])


def test_histories_do_not_share_running_distributions():
    Xa, fa = _flights([20, 20])
    Xb, fb = _flights([0, 19])
    X = np.vstack([Xb, Xa])  # history order in the input does not matter
    history = np.r_[np.full(len(Xb), "b"), np.full(len(Xa), "a")]
    out = BaselineDetector(running_window=3).fit(BASELINE).detect(X, np.r_[fb, fa], history=history)
    np.testing.assert_array_equal(out.history, ["a", "a", "b", "b"])
    np.testing.assert_allclose(out.confidence[:, 0], [1.0, 1.0, 0.0, 19 / 40], atol=1e-15)
    np.testing.assert_array_equal(out.alarm[:, 0], [True, True, False, False])


def test_per_group_baselines_give_each_group_its_threshold():
    base = np.r_[np.arange(100.0), np.arange(100.0) + 1000.0][:, None]
    groups = np.r_[np.zeros(100, int), np.ones(100, int)]
    det = BaselineDetector(running_window=1).fit(base, groups=groups)
    np.testing.assert_array_equal(det.groups_, [0, 1])
    np.testing.assert_allclose(det.threshold_[:, 0], [94.05, 1094.05], atol=1e-9)
    X = np.full((40, 1), 500.0)  # above group 0's threshold, below group 1's
    two = np.repeat([0, 1], 20)
    out = det.detect(X, two, history=two, baseline_groups=two)
    np.testing.assert_array_equal(out.alarm[:, 0], [True, False])
    with pytest.raises(BadInputError) as err:
        det.detect(X, np.zeros(40), baseline_groups=np.full(40, 7))
    assert str(err.value) == "baseline_groups: group 7 has no baseline"


def test_lower_and_two_sided_directions():
    X = np.r_[np.full(20, 200.0), np.full(20, -50.0)][:, None]  # flight 0 above 94.05, flight 1 below 4.95
    flights = np.repeat([0, 1], 20)
    run = {d: BaselineDetector(running_window=1, direction=d).fit(BASELINE).detect(X, flights)
           for d in ("upper", "lower", "two-sided")}
    np.testing.assert_array_equal(run["upper"].alarm[:, 0], [True, False])
    np.testing.assert_array_equal(run["lower"].alarm[:, 0], [False, True])
    np.testing.assert_array_equal(run["two-sided"].alarm[:, 0], [True, True])
    np.testing.assert_allclose(run["lower"].confidence[:, 0], [0.0, 1.0])


def test_undefined_windows_leave_both_distributions():
    base = np.r_[np.arange(100.0), np.full(50, np.nan)][:, None]
    det = BaselineDetector(running_window=1).fit(base)
    assert det.threshold_ == pytest.approx([94.05], abs=1e-12)
    X = np.r_[np.full(19, 200.0), 10.0, np.full(30, np.nan)][:, None]  # 19 of 20 defined windows above
    out = det.detect(X, np.zeros(50))
    assert out.confidence[0, 0] == pytest.approx(0.95, abs=1e-15) and out.alarm[0, 0]
    empty = det.detect(np.full((5, 1), np.nan), np.zeros(5))
    assert np.isnan(empty.confidence[0, 0]) and not empty.alarm[0, 0] and np.isnan(empty.features[0, 0])


def test_healthy_noise_raises_no_alarm_and_a_shift_does():
    rng = np.random.default_rng(11)
    det = BaselineDetector(running_window=5).fit(rng.standard_normal((400, 3)))
    flights = np.repeat(np.arange(200), 20)
    healthy = det.detect(rng.standard_normal((4000, 3)), flights)
    assert not healthy.alarm.any()
    assert 0.0 < np.nanmean(healthy.confidence) < 0.1  # about 5 % of healthy windows lie above the 95th pct
    shifted = rng.standard_normal((4000, 3)) + np.array([0.0, 4.0, 0.5])  # feature 1 moves by 4 sigma
    out = det.detect(shifted, flights)
    assert out.alarm[4:, 1].all() and not out.alarm[:, 0].any() and not out.alarm[:, 2].any()


def test_fit_returns_self_clone_and_bad_input():
    det = BaselineDetector(running_window=3, direction=["upper", "lower"])
    assert det.fit(np.c_[BASELINE, BASELINE]) is det
    assert clone(det).get_params() == det.get_params() and not hasattr(clone(det), "threshold_")
    with pytest.raises(BadInputError) as err:
        BaselineDetector(direction="sideways").fit(BASELINE)
    assert str(err.value) == "direction: must be one of upper, lower, two-sided, got 'sideways'"
    with pytest.raises(BadInputError) as err:
        BaselineDetector().fit(BASELINE[:10])
    assert str(err.value) == "X: the baseline has 10 defined windows of feature 0, fewer than min_baseline=20"
    with pytest.raises(BadInputError) as err:
        BaselineDetector(alarm_fraction=1.0).fit(BASELINE)
    assert str(err.value) == "alarm_fraction: must be a number in [0.5, 1), got 1.0"
    with pytest.raises(BadInputError) as err:
        BaselineDetector().fit(BASELINE).detect(np.ones((3, 2)), np.zeros(3))
    assert str(err.value) == "X: has 2 features, the detector was fitted on 1"


def test_a_feature_never_defined_in_a_group_is_not_watched_there():
    """Feature 1 has no window at all in group "b" (watched in other phases only): NaN thresholds there, its
    windows there never count; a feature with too few windows in a group is still refused."""
    rng = np.random.default_rng(5)
    X = rng.standard_normal((60, 2))
    groups = np.repeat(["a", "b"], 30)
    X[30:, 1] = np.nan
    det = BaselineDetector(running_window=1, min_baseline=20).fit(X, groups=groups)
    assert np.isfinite(det.threshold_[0]).all() and np.isnan(det.threshold_[1, 1])
    probe = np.full((4, 2), 5.0)  # far above every threshold
    out = det.detect(probe, np.arange(4), baseline_groups=np.array(["a", "a", "b", "b"]))
    assert out.alarm[:2].all()  # group a: both features alarm
    assert out.alarm[2:, 0].all() and not out.alarm[2:, 1].any() and np.isnan(out.confidence[2:, 1]).all()
    X[35:, 1] = np.nan
    X[30:35, 1] = 0.0  # 5 defined windows of feature 1 in group b
    with pytest.raises(BadInputError) as err:
        BaselineDetector(min_baseline=20).fit(X, groups=groups)
    assert str(err.value) == ("X: the baseline of group 'b' has 5 defined windows of feature 1, fewer than "
                              "min_baseline=20")


def test_latch_keeps_an_alarm_raised_within_its_history_only():
    """Hand case: two histories; an alarm raised at flight 2 of history 'a' stays for its flights 3-4, and
    history 'b' starts unraised; a feature never raised stays unraised."""
    from phm.detection import latch

    alarm = np.array([[0, 0], [1, 0], [0, 0], [0, 0], [0, 0], [0, 1], [0, 0]], dtype=bool)
    history = np.array(["a", "a", "a", "a", "b", "b", "b"])
    expected = np.array([[0, 0], [1, 0], [1, 0], [1, 0], [0, 0], [0, 1], [0, 1]], dtype=bool)
    np.testing.assert_array_equal(latch(alarm, history), expected)
    assert not latch(alarm, history)[4].any()  # history b is not touched by a's alarm
    with pytest.raises(BadInputError,
                       match=r"^history: needs one label per row of alarm \(7\), got shape \(6,\)$"):
        latch(alarm, history[:6])
