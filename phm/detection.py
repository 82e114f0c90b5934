"""Fault detection: a healthy baseline per feature, running distributions, the alarm rule and Eq. 8's confidence.

Section 5.1 of the seed: the running distribution of each feature is compared with a baseline distribution of
the same feature in healthy condition, "obtained monitoring the behavior of the EHSA during its first
flight-hours"; "the fault declaration is provided whenever the 95 % of the running distribution overcomes the
95th percentile of the baseline distribution", and at each time the confidence of the i-th fault mode is

    c_i,t = p(y_i,t > y_th)                                   (Eq. 8)

Here the distributions are the empirical ones of the per-window feature values (one value per feature window,
e.g. 1 s of flight), so

- the threshold is the `quantile` (0.95) quantile of the baseline windows (numpy's linear interpolation);
- the running distribution at flight k of a history is the set of windows of its last `running_window` flights
  (k included), or of its last `running_window` windows up to the end of flight k (``running_unit="windows"``);
- the confidence is the fraction of the running distribution beyond the threshold, and the alarm is raised when
  that fraction is at least `alarm_fraction` (0.95): "95 % of the running distribution overcomes" the threshold
  and c >= 0.95 are the same statement for an empirical distribution.

A feature whose fault lowers it is watched with ``direction="lower"`` (the 1 - quantile of the baseline, and
c = p(y < y_th)); ``"two-sided"`` watches both tails and reports the larger confidence. Windows where a feature
is not defined (NaN, e.g. `f_HALeak` when the rod never slowed below its speed threshold) are left out of both
distributions.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from bench_data.errors import BadInputError

DIRECTIONS = ("upper", "lower", "two-sided")


def latch(alarm: np.ndarray, history: np.ndarray) -> np.ndarray:
    """Alarms latched within each history: once a feature's alarm is raised it stays raised for the rest of its
    history (a declared fault stands until maintenance clears it; an internal leakage does not heal).

    Parameters
    ----------
    alarm : array of bool (n_flights, n_features)
        Per-flight alarms, rows in time order within each history (as `Detection` gives them).
    history : array (n_flights,)
        The history of each row; a history's rows are contiguous.
    """
    alarm = np.asarray(alarm, dtype=bool)
    history = np.asarray(history)
    if alarm.ndim != 2 or history.shape != (alarm.shape[0],):
        raise BadInputError("history", f"needs one label per row of alarm ({alarm.shape[0]}), got shape "
                                       f"{history.shape}")
    out = alarm.copy()
    starts = np.flatnonzero(np.r_[True, history[1:] != history[:-1]])
    for a, b in zip(starts, np.r_[starts[1:], len(history)], strict=True):
        out[a:b] = np.logical_or.accumulate(alarm[a:b], axis=0)
    return out
RUNNING_UNITS = ("flights", "windows")


@dataclasses.dataclass(frozen=True)
class Detection:
    """Per-flight output of `BaselineDetector.detect`, rows in the order (history, flight) sorted.

    Attributes
    ----------
    history, flight : ndarray (n_flights,)
        The history label and the flight label of each row.
    features : ndarray (n_flights, n_features)
        The per-flight feature vector: the median of the flight's windows (NaN if none defined).
    confidence : ndarray (n_flights, n_features)
        Eq. 8, p(y > y_th) over the running distribution at the end of the flight (NaN if it is empty).
    alarm : ndarray of bool (n_flights, n_features)
        ``confidence >= alarm_fraction``.
    """

    history: np.ndarray
    flight: np.ndarray
    features: np.ndarray
    confidence: np.ndarray
    alarm: np.ndarray


class BaselineDetector(BaseEstimator):
    """Healthy-baseline thresholds per feature and the seed's alarm rule over running distributions.

    Parameters
    ----------
    quantile : float, default 0.95
        Quantile of the baseline distribution taken as threshold (the seed's 95th percentile).
    alarm_fraction : float, default 0.95
        Fraction of the running distribution that must lie beyond the threshold for an alarm (the seed's 95 %).
    running_window : int, default 5
        Length of the running distribution, in `running_unit`.
    running_unit : {"flights", "windows"}, default "flights"
    direction : {"upper", "lower", "two-sided"} or sequence of them (one per feature), default "upper"
        Which tail of the baseline a fault moves the feature into.
    min_baseline : int, default 20
        Fewest defined baseline windows per feature (and group) accepted in `fit`. A feature with no defined
        window at all in a group (e.g. one watched only in some flight phases) gets NaN thresholds there: it is
        not monitored in that group, and its windows there never count in a running distribution.

    Attributes
    ----------
    n_features_in_ : int
    groups_ : ndarray or None
        Labels of the per-group baselines (e.g. actuators), None for one common baseline.
    threshold_ : ndarray (n_features,) or (n_groups, n_features)
        Upper threshold, the `quantile` quantile of the baseline.
    lower_threshold_ : ndarray, same shape
        Lower threshold, the 1 - `quantile` quantile.
    median_ : ndarray, same shape
        Baseline median (used to normalise features for the classifier).
    directions_ : list of str (n_features,)
    """

    def __init__(
        self,
        quantile: float = 0.95,
        alarm_fraction: float = 0.95,
        running_window: int = 5,
        running_unit: str = "flights",
        direction: str | Sequence[str] = "upper",
        min_baseline: int = 20,
    ):
        self.quantile = quantile
        self.alarm_fraction = alarm_fraction
        self.running_window = running_window
        self.running_unit = running_unit
        self.direction = direction
        self.min_baseline = min_baseline

    def _check_params(self, n_features: int) -> list[str]:
        for name in ("quantile", "alarm_fraction"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating)) and 0.5 <= value < 1):
                raise BadInputError(name, f"must be a number in [0.5, 1), got {value!r}")
        if not (isinstance(self.running_window, (int, np.integer)) and self.running_window >= 1):
            raise BadInputError("running_window", f"must be a positive integer, got {self.running_window!r}")
        if self.running_unit not in RUNNING_UNITS:
            raise BadInputError("running_unit",
                                f"must be one of {', '.join(RUNNING_UNITS)}, got {self.running_unit!r}")
        if not (isinstance(self.min_baseline, (int, np.integer)) and self.min_baseline >= 1):
            raise BadInputError("min_baseline", f"must be a positive integer, got {self.min_baseline!r}")
        directions = [self.direction] * n_features if isinstance(self.direction, str) else list(self.direction)
        if len(directions) != n_features:
            raise BadInputError("direction", f"needs one entry per feature ({n_features}), got {len(directions)}")
        for d in directions:
            if d not in DIRECTIONS:
                raise BadInputError("direction", f"must be one of {', '.join(DIRECTIONS)}, got {d!r}")
        return directions

    @staticmethod
    def _as_matrix(X, where: str) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[0] == 0 or X.shape[1] == 0:
            raise BadInputError(where, f"must be a non-empty 2-D array (windows x features), got shape {X.shape}")
        if np.isinf(X).any():
            raise BadInputError(where, "holds infinite values")
        return X

    def fit(self, X, y=None, *, groups=None) -> BaselineDetector:
        """Learn the thresholds from healthy per-window features `X` (n_windows, n_features); returns `self`.

        `groups` (n_windows,) gives one baseline per label (e.g. each actuator's first flight hours); without
        it one baseline serves every window (e.g. the healthy fleet). `y` is ignored.
        """
        X = self._as_matrix(X, "X")
        self.directions_ = self._check_params(X.shape[1])
        self.n_features_in_ = X.shape[1]
        if groups is None:
            self.groups_ = None
            rows = [X]
        else:
            groups = np.asarray(groups)
            if groups.shape != (X.shape[0],):
                raise BadInputError("groups",
                                    f"needs one label per window ({X.shape[0]}), got shape {groups.shape}")
            self.groups_ = np.unique(groups)
            rows = [X[groups == g] for g in self.groups_]
        stats = []
        for g, block in enumerate(rows):
            counts = np.sum(~np.isnan(block), axis=0)
            short = (counts > 0) & (counts < self.min_baseline)
            if short.any() or not counts.any():
                j = int(np.argmax(short)) if short.any() else 0
                label = "" if self.groups_ is None else f" of group {np.asarray(self.groups_[g]).item()!r}"
                raise BadInputError("X", f"the baseline{label} has {int(counts[j])} defined windows of feature "
                                         f"{j}, fewer than min_baseline={self.min_baseline}")
            with warnings.catch_warnings():  # a feature never defined in a group: NaN, not monitored there
                warnings.simplefilter("ignore", RuntimeWarning)
                stats.append(np.nanquantile(block, [1 - self.quantile, 0.5, self.quantile], axis=0))
        stats = np.array(stats)  # (n_groups, 3, n_features)
        pick = (lambda a: a[0]) if self.groups_ is None else (lambda a: a)
        self.lower_threshold_ = pick(stats[:, 0, :])
        self.median_ = pick(stats[:, 1, :])
        self.threshold_ = pick(stats[:, 2, :])
        return self

    def thresholds_for(self, groups=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lower threshold, median and upper threshold for each label of `groups` (rows), or the common ones."""
        check_is_fitted(self)
        if self.groups_ is None:
            n = 1 if groups is None else len(groups)
            return tuple(np.broadcast_to(a, (n, self.n_features_in_))
                         for a in (self.lower_threshold_, self.median_, self.threshold_))
        if groups is None:
            raise BadInputError("baseline_groups", "the detector was fitted per group: give each window's group")
        groups = np.asarray(groups)
        index = np.searchsorted(self.groups_, groups)
        index = np.clip(index, 0, len(self.groups_) - 1)
        unknown = self.groups_[index] != groups
        if unknown.any():
            raise BadInputError("baseline_groups",
                                f"group {np.asarray(groups[unknown][0]).item()!r} has no baseline")
        return self.lower_threshold_[index], self.median_[index], self.threshold_[index]

    def detect(self, X, flight, history=None, baseline_groups=None) -> Detection:
        """Per-flight feature vector, Eq. 8 confidence and alarm vector of per-window features `X`.

        Parameters
        ----------
        X : array (n_windows, n_features)
            Per-window feature values, in time order within each history.
        flight : array (n_windows,)
            Flight label of each window (sortable: flights are taken in sorted order within a history).
        history : array (n_windows,), optional
            The sequence a window belongs to (e.g. an actuator's flight history); running distributions never
            cross histories. Default: one history.
        baseline_groups : array (n_windows,), optional
            The baseline group of each window (required when the detector was fitted with groups).
        """
        check_is_fitted(self)
        X = self._as_matrix(X, "X")
        if X.shape[1] != self.n_features_in_:
            raise BadInputError("X",
                                f"has {X.shape[1]} features, the detector was fitted on {self.n_features_in_}")
        n = X.shape[0]
        flight = np.asarray(flight)
        history = np.zeros(n, dtype=int) if history is None else np.asarray(history)
        for name, arr in (("flight", flight), ("history", history)):
            if arr.shape != (n,):
                raise BadInputError(name, f"needs one label per window ({n}), got shape {arr.shape}")
        lower, _, upper = self.thresholds_for(baseline_groups)
        if lower.shape[0] == 1:
            lower, upper = np.broadcast_to(lower, X.shape), np.broadcast_to(upper, X.shape)
        directions = np.array(self.directions_)
        # a window counts where the feature and its group's threshold are defined (NaN: not monitored there)
        defined = ~np.isnan(X) & ~np.isnan(upper) & ~np.isnan(lower)
        with np.errstate(invalid="ignore"):
            above = np.greater(X, upper) & defined & (directions != "lower")
            below = np.less(X, lower) & defined & (directions != "upper")
        order = np.lexsort((np.arange(n), flight, history))  # stable: time order kept inside a flight
        X, defined, above, below = X[order], defined[order], above[order], below[order]
        flight, history = flight[order], history[order]
        new_flight = np.r_[True, (flight[1:] != flight[:-1]) | (history[1:] != history[:-1])]
        starts = np.flatnonzero(new_flight)
        ends = np.r_[starts[1:], n]  # windows of flight r: starts[r]:ends[r]
        history_of = history[starts]
        first_flight_of_history = np.r_[True, history_of[1:] != history_of[:-1]]
        history_start = np.maximum.accumulate(np.where(first_flight_of_history, np.arange(len(starts)), 0))
        if self.running_unit == "flights":
            first = np.maximum(np.arange(len(starts)) - self.running_window + 1, history_start)
            lo = starts[first]
        else:
            lo = np.maximum(ends - self.running_window, starts[history_start])
        csum = lambda a: np.vstack([np.zeros((1, a.shape[1])), np.cumsum(a, axis=0)])  # noqa: E731
        c_def, c_above, c_below = csum(defined), csum(above), csum(below)
        count = c_def[ends] - c_def[lo]
        with np.errstate(invalid="ignore", divide="ignore"):
            conf_up = (c_above[ends] - c_above[lo]) / count
            conf_low = (c_below[ends] - c_below[lo]) / count
        confidence = np.where(directions == "upper", conf_up,
                              np.where(directions == "lower", conf_low, np.fmax(conf_up, conf_low)))
        confidence = np.where(count > 0, confidence, np.nan)
        alarm = np.nan_to_num(confidence, nan=0.0) >= self.alarm_fraction
        features = np.full((len(starts), X.shape[1]), np.nan)
        for r, (a, b) in enumerate(zip(starts, ends, strict=True)):
            block = X[a:b]
            ok = defined[a:b].any(axis=0)
            if ok.any():
                features[r, ok] = np.nanmedian(block[:, ok], axis=0)
        return Detection(history=history_of, flight=flight[starts], features=features, confidence=confidence,
                         alarm=alarm)
