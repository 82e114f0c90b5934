"""Measurement model y = f(x) + ν of the prognosis (seed §5.2): f fitted to feature-vs-severity data, ν a kernel
density of the residuals around the fit (not an assumed Gaussian).

The log-likelihood must be evaluated for every particle at every step (10,000 of them within a fraction of a
millisecond), so the log-density is tabulated once on a fine uniform grid (16,384 points over the residuals'
range ± 6 bandwidths) and looked up at the nearest grid point: an index computed by arithmetic costs a tenth of
`numpy.interp`'s binary search on unsorted particles, and with a spacing below 1/1000 bandwidth its error is
below 0.01 in log-density even in the tails. Beyond the grid the density is continued by the Gaussian kernel of
the extreme residual, which dominates there.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import gaussian_kde
from sklearn.base import BaseEstimator

__all__ = ["KDEMeasurementModel"]


class KDEMeasurementModel(BaseEstimator):
    """Polynomial fit of a feature against the fault severity, with a Gaussian-kernel density of the residuals.

    Parameters
    ----------
    degree : int
        Degree of the polynomial f (1: the linear dependency the seed reports for f_HALeak).
    bandwidth : str or float
        `bw_method` of `scipy.stats.gaussian_kde` ("scott", "silverman" or a factor).
    grid_points : int
        Points of the tabulated log-density (nearest-point lookup).

    Attributes
    ----------
    coef_ : ndarray, shape (degree + 1,)
        Polynomial coefficients, highest power first (`numpy.polyval` order).
    residuals_ : ndarray
    bandwidth_ : float
        Kernel standard deviation, in feature units.
    grid_, log_density_ : ndarray, shape (grid_points,)
    x_range_ : tuple of float
        Severity range of the fitting data.
    """

    def __init__(self, degree: int = 1, bandwidth: str | float = "scott", grid_points: int = 16384):
        self.degree = degree
        self.bandwidth = bandwidth
        self.grid_points = grid_points

    def fit(self, x: np.ndarray, y: np.ndarray) -> KDEMeasurementModel:
        """Fit f to severities `x` and features `y` (1-D, same length); returns self."""
        xa = np.asarray(x, dtype=float).reshape(-1)
        ya = np.asarray(y, dtype=float).reshape(-1)
        if xa.shape != ya.shape:
            raise ValueError(f"x, y: expected equal lengths, got {xa.size} and {ya.size}")
        if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
            raise ValueError("x, y: every value must be finite")
        if isinstance(self.degree, bool) or not isinstance(self.degree, (int, np.integer)) or self.degree < 0:
            raise ValueError(f"degree: expected a non-negative integer, got {self.degree!r}")
        if np.unique(xa).size <= self.degree + 1:
            raise ValueError(f"x: need more than {self.degree + 1} distinct severities to fit degree "
                             f"{self.degree} and its residuals, got {np.unique(xa).size}")
        if self.grid_points < 16:
            raise ValueError(f"grid_points: expected at least 16, got {self.grid_points!r}")
        self.coef_ = np.polyfit(xa, ya, int(self.degree))
        r = ya - np.polyval(self.coef_, xa)
        if not np.ptp(r) > 0:
            raise ValueError("y: the residuals around the fit are all equal, their density is undefined")
        kde = gaussian_kde(r, bw_method=self.bandwidth)
        self.residuals_ = r
        self.bandwidth_ = float(np.sqrt(kde.covariance[0, 0]))
        h = self.bandwidth_
        self.grid_ = np.linspace(r.min() - 6 * h, r.max() + 6 * h, int(self.grid_points))
        self.log_density_ = np.log(np.maximum(kde(self.grid_), np.finfo(float).tiny))
        self._scale = (self.grid_.size - 1) / (self.grid_[-1] - self.grid_[0])
        self._offset = 0.5 - self.grid_[0] * self._scale
        self.x_range_ = (float(xa.min()), float(xa.max()))
        self._r_lo, self._r_hi = float(r.min()), float(r.max())
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The noiseless feature f(x)."""
        return np.polyval(self.coef_, np.asarray(x, dtype=float))

    def log_noise_density(self, r: np.ndarray) -> np.ndarray:
        """log p_ν(r) of residuals `r` (any shape)."""
        r = np.asarray(r, dtype=float)
        g, ld, h = self.grid_, self.log_density_, self.bandwidth_
        u = r * self._scale
        u += self._offset
        i = u.astype(np.intp)
        np.clip(i, 0, g.size - 1, out=i)
        out = ld.take(i)
        if r.size and r.max() > g[-1]:
            hi = r > g[-1]
            out[hi] = ld[-1] - ((r[hi] - self._r_hi) ** 2 - (g[-1] - self._r_hi) ** 2) / (2 * h * h)
        if r.size and r.min() < g[0]:
            lo = r < g[0]
            out[lo] = ld[0] - ((r[lo] - self._r_lo) ** 2 - (g[0] - self._r_lo) ** 2) / (2 * h * h)
        return out

    def log_likelihood(self, y: float, particles: np.ndarray) -> np.ndarray:
        """log p(y | x_i) for every particle (shape (n, 1) or (n,)): the `SIRFilter` log-likelihood."""
        x = np.asarray(particles, dtype=float)
        x = x[:, 0] if x.ndim == 2 else x
        if self.coef_.size != 2:
            return self.log_noise_density(float(y) - self.predict(x))
        # linear f (the hot path): the table index u = (y - a x - b) scale + offset in two passes, the residual
        # itself only where a particle falls off the table
        a, b = self.coef_
        u = x * (-a * self._scale)
        u += (float(y) - b) * self._scale + self._offset
        i = u.astype(np.intp)
        n = self.grid_.size
        if i.min() >= 0 and i.max() <= n - 1:
            return self.log_density_.take(i)
        off = np.flatnonzero((u < 0) | (u > n - 1))  # off the table: the tails, for these only
        np.clip(i, 0, n - 1, out=i)
        out = self.log_density_.take(i)
        out[off] = self.log_noise_density(float(y) - (a * x[off] + b))
        return out

    def invert(self, y: float | np.ndarray) -> float | np.ndarray:
        """The severity whose noiseless feature is `y` (f monotone over the fitted range extended by half)."""
        lo, hi = self.x_range_
        xs = np.linspace(lo - 0.5 * (hi - lo), hi + 0.5 * (hi - lo), 4001)
        fs = self.predict(xs)
        if fs[-1] < fs[0]:
            xs, fs = xs[::-1], fs[::-1]
        if np.any(np.diff(fs) < 0):
            raise ValueError("coef_: the fitted feature is not monotone in the severity, it cannot be inverted")
        out = np.interp(y, fs, xs)
        return float(out) if np.ndim(out) == 0 else out

    def sample_noise(self, size: int, rng: np.random.Generator) -> np.ndarray:
        """Draws of ν from the kernel density (a residual plus kernel noise)."""
        pick = self.residuals_[rng.integers(0, self.residuals_.size, size)]
        return pick + self.bandwidth_ * rng.standard_normal(size)
