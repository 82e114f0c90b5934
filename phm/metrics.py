"""Prognostic performance metrics of Saxena et al. (2010), scored on the remaining useful life (RUL).

A. Saxena, J. Celaya, B. Saha, S. Saha, K. Goebel, "Metrics for offline evaluation of prognostic performance",
*Int. J. Prognostics and Health Management* 1 (2010). Every function takes the prediction times `t` (n,), the RUL
samples `rul` (n, m) predicted at those times (m equally weighted samples each; a 1-D `rul` is one point
prediction per time) and the true end of life `t_eol`, in one time unit (flight hours in the workbench). With
r*(t) = t_eol - t, t_P = t[0] (the first prediction) and t_λ = t_P + λ (t_eol - t_P); "the prediction at t_λ" is
the last one at or before t_λ. A sample is "within" bounds when lower <= sample <= upper (closed interval).

Where ProgPy (`progpy.metrics`) differs: ProgPy scores the time of event (ToE = t + RUL) against the true ToE.
Its `alpha_lambda` takes λ as an absolute prediction time and scores the first prediction at or after it (here
the last at or before t_λ), with the bounds t_eol ± α (t_eol - t), the same as RUL within (1 ± α) r*, and
counts samples strictly inside them; its `prognostic_horizon` takes any criterion and returns None when it is
never met (here 0); its relative accuracy divides the error by t_eol (ToE) where Saxena's RA on the RUL divides by
r*(t_λ), so RA_ProgPy = 1 - (1 - RA) r*/t_eol, and its CRA averages over every prediction, unweighted.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "alpha_lambda",
    "alpha_lambda_mass",
    "convergence",
    "cumulative_relative_accuracy",
    "lambda_index",
    "prognostic_horizon",
    "relative_accuracy",
]


def _check(t: np.ndarray, rul: np.ndarray, t_eol: float) -> tuple[np.ndarray, np.ndarray, float]:
    tt = np.asarray(t, dtype=float)
    if tt.ndim != 1 or tt.size == 0:
        raise ValueError(f"t: expected a non-empty 1-D array of prediction times, got shape {tt.shape}")
    if not np.all(np.isfinite(tt)) or np.any(np.diff(tt) <= 0):
        raise ValueError("t: prediction times must be finite and strictly increasing")
    r = np.asarray(rul, dtype=float)
    if r.ndim == 1:
        r = r[:, None]
    if r.ndim != 2 or r.shape[0] != tt.size or r.shape[1] == 0:
        raise ValueError(f"rul: expected shape ({tt.size}, m) (samples per prediction time), got {np.shape(rul)}")
    if np.any(np.isnan(r)):
        raise ValueError("rul: samples must not be NaN")
    eol = float(t_eol)
    if not np.isfinite(eol):
        raise ValueError("t_eol: expected a finite end of life")
    if tt[-1] >= eol:
        raise ValueError(f"t: every prediction time must be before t_eol = {eol:g} (last is {tt[-1]:g})")
    return tt, r, eol


def _check_fraction(name: str, value: float, *, zero: bool = True) -> float:
    v = float(value)
    if not (np.isfinite(v) and (v >= 0 if zero else v > 0) and v <= 1):
        raise ValueError(f"{name}: expected a value in {'[0' if zero else '(0'}, 1], got {value!r}")
    return v


def _statistic(samples: np.ndarray, statistic: str) -> np.ndarray:
    if statistic == "mean":
        return samples.mean(axis=-1)
    if statistic == "median":
        return np.median(samples, axis=-1)
    raise ValueError(f"statistic: expected 'mean' or 'median', got {statistic!r}")


def lambda_index(t: np.ndarray, t_eol: float, lam: float) -> int:
    """Index of the prediction at t_λ = t_P + λ (t_eol - t_P): the last with t <= t_λ.

    A relative tolerance of 1e-12 of t_eol - t_P absorbs the rounding of t_λ, so a prediction made exactly at
    t_λ counts as at or before it.
    """
    tt = np.asarray(t, dtype=float)
    lam = _check_fraction("lam", lam)
    t_lam = tt[0] + lam * (t_eol - tt[0])
    return int(np.searchsorted(tt, t_lam + 1e-12 * (t_eol - tt[0]), side="right") - 1)


def relative_accuracy(
    t: np.ndarray, rul: np.ndarray, t_eol: float, lam: float = 0.5, statistic: str = "mean"
) -> float:
    """Relative accuracy at t_λ: RA = 1 - |r*(t_λ) - RUL(t_λ)| / r*(t_λ).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Prediction times, strictly increasing, all before `t_eol`.
    rul : ndarray, shape (n, m) or (n,)
        RUL samples at each prediction time.
    t_eol : float
        True end of life.
    lam : float in [0, 1]
        Fraction of the way from the first prediction to the end of life.
    statistic : {"mean", "median"}
        The point prediction taken from the samples.

    Returns
    -------
    float
        1 for a perfect prediction; negative when the error exceeds r*.
    """
    tt, r, eol = _check(t, rul, t_eol)
    i = lambda_index(tt, eol, lam)
    true = eol - tt[i]
    return float(1.0 - abs(true - _statistic(r[i], statistic)) / true)


def cumulative_relative_accuracy(
    t: np.ndarray,
    rul: np.ndarray,
    t_eol: float,
    lam: float = 1.0,
    weights: np.ndarray | None = None,
    statistic: str = "mean",
) -> float:
    """Cumulative relative accuracy: the weighted mean of the RA of every prediction with t <= t_λ.

    Parameters
    ----------
    t, rul, t_eol, statistic
        As for `relative_accuracy`.
    lam : float in [0, 1]
        Predictions up to t_λ count (1: all of them).
    weights : ndarray, shape (n,), optional
        Non-negative weight of each prediction time (those after t_λ are ignored); default equal.

    Returns
    -------
    float
    """
    tt, r, eol = _check(t, rul, t_eol)
    i = lambda_index(tt, eol, lam)
    true = eol - tt[: i + 1]
    ra = 1.0 - np.abs(true - _statistic(r[: i + 1], statistic)) / true
    if weights is None:
        return float(ra.mean())
    w = np.asarray(weights, dtype=float)
    if w.shape != tt.shape:
        raise ValueError(f"weights: expected shape {tt.shape} (one per prediction time), got {w.shape}")
    w = w[: i + 1]
    if not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError("weights: expected finite non-negative weights with a positive sum up to t_lambda")
    return float(np.dot(w, ra) / w.sum())


def _mass_within(samples: np.ndarray, lower: float | np.ndarray, upper: float | np.ndarray) -> np.ndarray:
    return np.mean((samples >= np.expand_dims(lower, -1)) & (samples <= np.expand_dims(upper, -1)), axis=-1)


def prognostic_horizon(
    t: np.ndarray, rul: np.ndarray, t_eol: float, alpha: float = 0.2, beta: float = 0.5
) -> float:
    """Prognostic horizon: t_eol - t_i for the first prediction whose RUL mass within r*(t_i) ± α t_eol is >= β.

    Parameters
    ----------
    t, rul, t_eol
        As for `relative_accuracy`.
    alpha : float in (0, 1]
        Half-width of the accuracy band, as a fraction of `t_eol`.
    beta : float in [0, 1]
        Least probability mass that must fall in the band.

    Returns
    -------
    float
        The horizon, in the unit of `t`; 0 when no prediction meets the criterion.
    """
    tt, r, eol = _check(t, rul, t_eol)
    alpha = _check_fraction("alpha", alpha, zero=False)
    beta = _check_fraction("beta", beta)
    true = eol - tt
    mass = _mass_within(r, true - alpha * eol, true + alpha * eol)
    hits = np.flatnonzero(mass >= beta)
    return float(eol - tt[hits[0]]) if hits.size else 0.0


def alpha_lambda(
    t: np.ndarray, rul: np.ndarray, t_eol: float, alpha: float = 0.2, lam: float = 0.5, beta: float = 0.5
) -> bool:
    """α-λ accuracy: whether the RUL mass within (1 ± α) r*(t_λ) at the prediction at t_λ is at least β.

    Parameters
    ----------
    t, rul, t_eol
        As for `relative_accuracy`.
    alpha : float in (0, 1]
        Relative half-width of the cone around the true RUL.
    lam : float in [0, 1]
        Where the prediction is scored, as for `relative_accuracy`.
    beta : float in [0, 1]
        Least probability mass that must fall in the cone.

    Returns
    -------
    bool
    """
    tt, r, eol = _check(t, rul, t_eol)
    alpha = _check_fraction("alpha", alpha, zero=False)
    beta = _check_fraction("beta", beta)
    i = lambda_index(tt, eol, lam)
    true = eol - tt[i]
    return bool(_mass_within(r[i], (1 - alpha) * true, (1 + alpha) * true) >= beta)


def alpha_lambda_mass(t: np.ndarray, rul: np.ndarray, t_eol: float, alpha: float = 0.2) -> np.ndarray:
    """The RUL mass within (1 ± α) r*(t_i) at every prediction time (the curve an α-λ plot shows), shape (n,)."""
    tt, r, eol = _check(t, rul, t_eol)
    alpha = _check_fraction("alpha", alpha, zero=False)
    true = eol - tt
    return _mass_within(r, (1 - alpha) * true, (1 + alpha) * true)


def convergence(t: np.ndarray, values: np.ndarray) -> float:
    """Convergence of a metric: distance from (t_P, 0) to the centroid of the area under its curve.

    Saxena et al. (2010), Eq. for C_M, with the metric M(t_i) held constant on [t_i, t_{i+1}):
    x_c = ½ Σ (t_{i+1}² - t_i²) M_i / Σ (t_{i+1} - t_i) M_i,
    y_c = ½ Σ (t_{i+1} - t_i) M_i² / Σ (t_{i+1} - t_i) M_i,
    C_M = sqrt((x_c - t_P)² + y_c²). A smaller value is faster convergence (of an error metric towards 0).

    Parameters
    ----------
    t : ndarray, shape (n,), n >= 2
        Times, strictly increasing; t_P = t[0].
    values : ndarray, shape (n,)
        The metric at those times (the last value closes the curve and carries no area).

    Returns
    -------
    float
    """
    tt = np.asarray(t, dtype=float)
    m = np.asarray(values, dtype=float)
    if tt.ndim != 1 or tt.size < 2:
        raise ValueError(f"t: expected at least two times, got shape {tt.shape}")
    if not np.all(np.isfinite(tt)) or np.any(np.diff(tt) <= 0):
        raise ValueError("t: times must be finite and strictly increasing")
    if m.shape != tt.shape or not np.all(np.isfinite(m)):
        raise ValueError(f"values: expected {tt.size} finite values, one per time, got shape {m.shape}")
    dt = np.diff(tt)
    mi = m[:-1]
    area = np.dot(dt, mi)
    if area == 0:
        raise ValueError("values: the metric curve has zero area, its centroid is undefined")
    x_c = 0.5 * np.dot(tt[1:] ** 2 - tt[:-1] ** 2, mi) / area
    y_c = 0.5 * np.dot(dt, mi**2) / area
    return float(np.hypot(x_c - tt[0], y_c))
