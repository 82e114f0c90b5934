"""PHM verdicts that flip (issue 23, item 2): alarm / no alarm of `phm.detection` and the predicted fault class
of `phm.classification`, each on hand-computed cases placed just either side of the decision boundary."""

from __future__ import annotations

import numpy as np
import pytest

from phm.classification import LinearSVMQP
from phm.detection import BaselineDetector

BASELINE = np.arange(100.0)[:, None]  # 0 .. 99: numpy's linear 95th percentile is 94 + 0.05 * 1 = 94.05


def _one_flight(values) -> tuple[np.ndarray, np.ndarray]:
    values = np.asarray(values, float)[:, None]
    return values, np.zeros(len(values), dtype=int)


def test_a_window_at_the_threshold_does_not_overcome_it_and_one_just_above_does():
    """Seed 5.1: the alarm needs the running distribution to *overcome* the 95th percentile (strictly above)."""
    det = BaselineDetector(running_window=1).fit(BASELINE)
    at = det.detect(*_one_flight([94.05] * 20))
    above = det.detect(*_one_flight([94.05 + 1e-9] * 20))
    assert at.confidence[0, 0] == 0.0 and not at.alarm[0, 0]
    assert above.confidence[0, 0] == 1.0 and above.alarm[0, 0]


@pytest.mark.parametrize("n_above, alarm", [(19, True), (18, False), (20, True)])
def test_the_alarm_fraction_is_inclusive(n_above, alarm):
    """19 of 20 windows beyond the threshold is exactly the 95 % alarm fraction: an alarm; 18 of 20 is not."""
    det = BaselineDetector(running_window=1).fit(BASELINE)
    out = det.detect(*_one_flight([200.0] * n_above + [10.0] * (20 - n_above)))
    assert out.confidence[0, 0] == pytest.approx(n_above / 20, abs=1e-15)
    assert bool(out.alarm[0, 0]) is alarm


def test_a_lowered_feature_alarms_only_when_watched_from_below():
    """Every window at 1.0, below the 5th percentile 4.95: an alarm for direction "lower" and "two-sided", none
    for "upper"."""
    X, flights = _one_flight([1.0] * 20)
    verdicts = {d: bool(BaselineDetector(running_window=1, direction=d).fit(BASELINE).detect(X, flights)
                        .alarm[0, 0]) for d in ("upper", "lower", "two-sided")}
    assert verdicts == {"upper": False, "lower": True, "two-sided": True}


def test_the_svm_class_flips_across_the_hand_computed_maximum_margin_hyperplane():
    """Separable classes: healthy units at x1 = 1, leaking ones at x1 = 3 (any x2). The maximum-margin
    hyperplane is x1 = 2 with w = (1, 0), b = -2 (margin 1 on both sides; x2 carries no information). With a
    large C the soft margin is the hard one: points 0.01 either side of x1 = 2 take the two classes."""
    X = np.array([[1.0, 0.0], [1.0, 2.0], [1.0, -1.0], [3.0, 0.0], [3.0, 2.0], [3.0, -1.0]])
    y = np.array(["healthy"] * 3 + ["internal_leakage"] * 3)
    svm = LinearSVMQP(C=1e4).fit(X, y)
    np.testing.assert_allclose(svm.coef_[0], [1.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(svm.intercept_, [-2.0], atol=1e-5)
    probe = np.array([[2.01, 5.0], [1.99, -5.0], [2.5, 0.0], [0.0, 0.0]])
    assert list(svm.predict(probe)) == ["internal_leakage", "healthy", "internal_leakage", "healthy"]
    np.testing.assert_allclose(svm.decision_function(probe), [0.01, -0.01, 0.5, -2.0], atol=1e-4)


def test_three_fault_classes_one_vs_rest_on_hand_separable_clusters():
    """Three tight clusters on the axes: each probe near a cluster takes that cluster's fault mode."""
    centres = {"internal_leakage": (4.0, 0.0), "magnets": (0.0, 4.0), "feedback_spring": (-4.0, -4.0)}
    offsets = np.array([[0.0, 0.0], [0.2, 0.1], [-0.1, 0.2], [0.1, -0.2]])
    X = np.vstack([np.array(c) + offsets for c in centres.values()])
    y = np.repeat(list(centres), len(offsets))
    svm = LinearSVMQP(C=100.0).fit(X, y)
    probes = np.array([[3.5, 0.3], [0.3, 3.5], [-3.5, -3.0]])
    assert list(svm.predict(probes)) == ["internal_leakage", "magnets", "feedback_spring"]
