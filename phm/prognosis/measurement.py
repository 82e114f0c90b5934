"""Measurement model y = f(x) + ν of the prognosis (seed §5.2): f fitted to feature-vs-severity data, ν a kernel
density of the residuals around the fit (not an assumed Gaussian).

With the oil temperature T of each measurement, f also carries a temperature term linear in T whose slope is
linear in the severity, f(x, T) = p(x) + (T - T_ref) (d1 x + d0): on the default fleet the leakage feature rises
by about 0.5 %/K of its healthy level when healthy and 1.4-1.7 %/K at 1.5-6 L/min (docs/FLEET.md, "Oil
temperature"), so a flight's temperature, not its leakage, set a third to a half of the flight-to-flight scatter.
Such a measurement is the pair (y, T); the log-likelihood is then that of the model at the measurement's T.

The log-likelihood must be evaluated for every particle at every step (10,000 of them within a fraction of a
millisecond), so the log-density is tabulated once on a fine uniform grid (16,384 points over the residuals'
range ± 6 bandwidths) and looked up at the nearest grid point: an index computed by arithmetic costs a tenth of
`numpy.interp`'s binary search on unsorted particles, and with a spacing below 1/1000 bandwidth its error is
below 0.01 in log-density even in the tails. Beyond the grid the density is continued by the Gaussian kernel of
the extreme residual, which dominates there.
"""

from __future__ import annotations

import copy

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
    reference_temperature : float
        T_ref of the temperature term, in the unit of the temperatures given to `fit` (degC in the fleet).
    pooling : {"partial", "none"}
        With groups: "none" keeps each group's own least-squares curve; "partial" shrinks it towards the mean
        curve by the empirical-Bayes weight B (B + C_g)^-1, C_g the covariance of the group's estimate from its
        own points and B the spread of the true curves between groups (the spread of the estimates less the mean
        C_g, floored at 0), so a group with few points borrows from the others.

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
    temperature_coef_ : ndarray (2,) or None
        (d1, d0) of the temperature term, None when fitted without temperatures.
    groups_ : list
        The group labels of the fit ([None] without groups).
    group_coef_ : dict or None
        Each group's polynomial (polyval order), None when fitted without groups.
    """

    def __init__(self, degree: int = 1, bandwidth: str | float = "scott", grid_points: int = 16384,
                 reference_temperature: float = 40.0, pooling: str = "partial"):
        self.degree = degree
        self.bandwidth = bandwidth
        self.grid_points = grid_points
        self.reference_temperature = reference_temperature
        self.pooling = pooling

    def fit(self, x: np.ndarray, y: np.ndarray, temperature: np.ndarray | None = None,
            groups: np.ndarray | None = None) -> KDEMeasurementModel:
        """Fit f to severities `x` and features `y` (1-D, same length), with the temperature term when each
        measurement's `temperature` is given; returns self.

        With `groups` (one label per point, e.g. the unit) each group gets its own polynomial p_g(x), the
        temperature term is shared, and the residual density is that of the points about their own group's
        curve; `coef_` is then the mean of the groups' polynomials and `for_group(g)` the model of group g.
        """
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
        if self.pooling not in ("partial", "none"):
            raise ValueError(f"pooling: expected 'partial' or 'none', got {self.pooling!r}")
        if self.grid_points < 16:
            raise ValueError(f"grid_points: expected at least 16, got {self.grid_points!r}")
        dT = None
        if temperature is not None:
            dT = np.asarray(temperature, dtype=float).reshape(-1) - float(self.reference_temperature)
            if dT.shape != xa.shape or not np.all(np.isfinite(dT)):
                raise ValueError(f"temperature: expected {xa.size} finite values, got {dT.size}")
            if not np.ptp(dT) > 0:
                raise ValueError("temperature: all equal, the temperature term cannot be fitted")
            if self.degree == 0:
                raise ValueError("degree: the temperature term's slope in the severity needs degree >= 1")
        powers = np.vander(xa, int(self.degree) + 1)  # x^k ... x, 1 (polyval order)
        index, self.groups_ = self._group_index(groups, xa)
        # one block of polynomial columns per group (one block without groups), then the shared temperature term
        blocks = [powers * (index == g)[:, None] for g in range(len(self.groups_))]
        shared = [] if dT is None else [(dT * xa)[:, None], dT[:, None]]
        beta = np.linalg.lstsq(np.hstack(blocks + shared), ya, rcond=None)[0]
        n_p = powers.shape[1]
        own = beta[: n_p * len(self.groups_)].reshape(len(self.groups_), n_p)
        self.temperature_coef_ = None if dT is None else beta[-2:]
        fitted = np.einsum("ij,ij->i", powers, own[index])
        if dT is not None:
            fitted += dT * (self.temperature_coef_[0] * xa + self.temperature_coef_[1])
        r = ya - fitted
        self.coef_ = own.mean(axis=0)
        if groups is not None and self.pooling == "partial" and len(self.groups_) > 2:
            own = self._shrink(own, powers, index, float(r @ r) / max(r.size - beta.size, 1))
        self.group_coef_ = None if groups is None else {g: own[k] for k, g in enumerate(self.groups_)}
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

    def _shrink(self, own: np.ndarray, powers: np.ndarray, index: np.ndarray, noise_var: float) -> np.ndarray:
        """Each group's curve shrunk towards the mean curve (see `pooling`); the residuals stay those about the
        groups' own least-squares curves (the measurement noise)."""
        covs = [noise_var * np.linalg.pinv(powers[index == g].T @ powers[index == g]) for g in range(len(own))]
        spread = np.cov(own.T).reshape(own.shape[1], own.shape[1]) - np.mean(covs, axis=0)
        vals, vecs = np.linalg.eigh(spread)
        between = (vecs * np.maximum(vals, 0.0)) @ vecs.T  # the PSD part: a negative spread is no spread
        centre = own.mean(axis=0)
        return np.array([centre + between @ np.linalg.solve(between + c, o - centre) for o, c in zip(own, covs,
                                                                                                   strict=True)])

    def _group_index(self, groups, xa: np.ndarray) -> tuple[np.ndarray, list]:
        if groups is None:
            return np.zeros(xa.size, dtype=int), [None]
        groups = np.asarray(groups).reshape(-1)
        if groups.shape != xa.shape:
            raise ValueError(f"groups: expected {xa.size} labels, got {groups.size}")
        labels, index = np.unique(groups, return_inverse=True)
        labels = [g.item() if hasattr(g, "item") else g for g in labels]
        for k, g in enumerate(labels):
            if np.unique(xa[index == k]).size <= self.degree:
                raise ValueError(f"groups: group {g!r} has {np.unique(xa[index == k]).size} distinct severities, "
                                 f"its own degree-{self.degree} curve needs more than {self.degree}")
        return index, labels

    def for_group(self, group) -> KDEMeasurementModel:
        """The model of one group of the fit: its own polynomial, the shared temperature term and noise density."""
        if not self.group_coef_ or group not in self.group_coef_:
            raise ValueError(f"group: {group!r} was not among the groups of the fit")
        view = copy.copy(self)
        view.coef_ = self.group_coef_[group]
        return view

    def coef_at(self, temperature: float | None = None) -> np.ndarray:
        """The polynomial of f(., T) in the severity at one `temperature` (polyval order); `coef_` without one."""
        if temperature is None:
            return self.coef_
        self._check_temperature_term()
        c = self.coef_.copy()
        c[-2:] += (float(temperature) - float(self.reference_temperature)) * self.temperature_coef_
        return c

    def predict(self, x: np.ndarray, temperature: np.ndarray | float | None = None) -> np.ndarray:
        """The noiseless feature f(x) (f(x, T) at `temperature`, scalar or one per x)."""
        x = np.asarray(x, dtype=float)
        out = np.polyval(self.coef_, x)
        if temperature is not None:
            self._check_temperature_term()
            dT = np.asarray(temperature, dtype=float) - float(self.reference_temperature)
            out = out + dT * (self.temperature_coef_[0] * x + self.temperature_coef_[1])
        return out

    def _check_temperature_term(self) -> None:
        if self.temperature_coef_ is None:
            raise ValueError("temperature: the model was fitted without temperatures, it has no temperature term")

    @staticmethod
    def _split(y) -> tuple[float, float | None]:
        """A measurement: the feature alone, or the pair (feature, temperature)."""
        if np.ndim(y) == 0:
            return float(y), None
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.size != 2:
            raise ValueError(f"y: expected a feature or a (feature, temperature) pair, got {y.size} values")
        return float(y[0]), float(y[1])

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
        """log p(y | x_i) for every particle (shape (n, 1) or (n,)): the `SIRFilter` log-likelihood. `y` is a
        feature value or the pair (feature, temperature)."""
        y, temperature = self._split(y)
        x = np.asarray(particles, dtype=float)
        x = x[:, 0] if x.ndim == 2 else x
        coef = self.coef_at(temperature)
        if coef.size != 2:
            return self.log_noise_density(y - np.polyval(coef, x))
        # linear f (the hot path): the table index u = (y - a x - b) scale + offset in two passes, the residual
        # itself only where a particle falls off the table
        a, b = coef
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

    def invert(self, y: float | np.ndarray, temperature: float | None = None) -> float | np.ndarray:
        """The severity whose noiseless feature is `y` (at `temperature`; f monotone over the fitted range
        extended by half)."""
        lo, hi = self.x_range_
        xs = np.linspace(lo - 0.5 * (hi - lo), hi + 0.5 * (hi - lo), 4001)
        fs = self.predict(xs, temperature)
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
