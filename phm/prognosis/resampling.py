"""Resampling schemes of the SIR particle filter, each one small function `scheme(weights, rng) -> indices`.

The signature follows the `particles` library (N. Chopin): `weights` are the normalised (or merely non-negative)
importance weights of the N particles, `rng` a `numpy.random.Generator`, and the result the N indices of the
particles kept (ancestors), sorted. Every scheme is unbiased: the expected number of copies of particle i is
N·w_i. They differ in the variance of those counts (multinomial > residual, stratified > systematic in
practice; Douc, Cappé & Moulines 2005, "Comparison of resampling schemes for particle filtering").
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["SCHEMES", "multinomial", "normalise_weights", "residual", "stratified", "systematic"]


def _checked(weights: np.ndarray) -> np.ndarray:
    """The weights as a float array, validated (not normalised)."""
    w = np.asarray(weights, dtype=float)
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"weights: expected a non-empty 1-D array, got shape {w.shape}")
    total = w.sum()
    if not (w.min() >= 0 and np.isfinite(total)):  # a NaN fails the comparison, an inf the sum
        raise ValueError("weights: every weight must be finite and non-negative")
    if total <= 0:
        raise ValueError("weights: the weights sum to zero")
    return w


def normalise_weights(weights: np.ndarray) -> np.ndarray:
    """Weights as a float array summing to one.

    Parameters
    ----------
    weights : array_like, shape (n,)
        Non-negative, finite, not all zero.

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    ValueError
        When `weights` is not 1-D and non-empty, has a negative or non-finite entry, or sums to zero.
    """
    w = _checked(weights)
    total = w.sum()
    return w if total == 1.0 else w / total


def _inverse_cdf(w: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Indices i with cumsum(w)[i-1] <= u < cumsum(w)[i], for sorted or unsorted uniforms `u` in [0, 1)."""
    cdf = np.cumsum(w)
    cdf[-1] = 1.0  # rounding must not leave a uniform above the last cumulative weight
    return np.searchsorted(cdf, u, side="right").clip(max=w.size - 1)


_ARANGE: dict[int, np.ndarray] = {}


def _arange(n: int) -> np.ndarray:
    """0..n-1, cached (read-only) for the particle counts a filter uses again and again."""
    a = _ARANGE.get(n)
    if a is None:
        if len(_ARANGE) > 16:
            _ARANGE.clear()
        a = _ARANGE[n] = np.arange(n)
        a.setflags(write=False)
    return a


def multinomial(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """N independent draws from the categorical distribution of the weights (sorted indices)."""
    w = normalise_weights(weights)
    return np.sort(_inverse_cdf(w, rng.random(w.size)))


def stratified(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One uniform draw in each of the N strata [k/N, (k+1)/N)."""
    w = normalise_weights(weights)
    n = w.size
    return _inverse_cdf(w, (np.arange(n) + rng.random(n)) / n)


def systematic(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One uniform draw U, then the N points (k + U)/N: the lowest-variance of the four in practice.

    Particle i receives the points in [C_{i-1}, C_i) of the cumulative weights C, ceil(N C_i - U) -
    ceil(N C_{i-1} - U) of them, counted without a search.
    """
    w = _checked(weights)
    n = w.size
    cdf = np.cumsum(w)
    cdf *= n / cdf[-1]
    cdf[-1] = n  # rounding must not lose the last point
    cdf -= rng.random()
    below = np.ceil(cdf).astype(np.intp)
    np.clip(below, 0, n, out=below)
    counts = np.empty(n, dtype=np.intp)
    counts[0] = below[0]
    np.subtract(below[1:], below[:-1], out=counts[1:])
    return np.repeat(_arange(n), counts)


def residual(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """floor(N·w_i) copies of each particle, the remaining R particles drawn multinomially from the residuals."""
    w = normalise_weights(weights)
    n = w.size
    scaled = n * w
    copies = np.floor(scaled).astype(np.int64)
    remaining = n - int(copies.sum())
    if remaining > 0:
        rest = scaled - copies
        extra = _inverse_cdf(rest / rest.sum(), rng.random(remaining))
        copies += np.bincount(extra, minlength=n)
    return np.repeat(np.arange(n), copies)


#: the schemes by the names `SIRFilter(resampling=...)` accepts
SCHEMES: dict[str, Callable[[np.ndarray, np.random.Generator], np.ndarray]] = {
    "systematic": systematic,
    "stratified": stratified,
    "residual": residual,
    "multinomial": multinomial,
}
