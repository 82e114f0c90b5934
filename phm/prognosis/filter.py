"""`SIRFilter`: a vectorised sequential-importance-resampling particle filter that serves any state-space model.

The model enters through two vectorised callables:

- `transition(particles, rng) -> particles`: propagates all particles, shape (n_particles, n_states), one step,
  drawing its process noise from `rng`;
- `log_likelihood(y, particles) -> (n_particles,)`: log p(y | x_i) of one measurement for every particle.

One `update(y)` is: resample (every step, or only when the effective sample size of the current weights has
fallen below `ess_threshold · n_particles`), propagate, reweight by the likelihood (Eq. 11 of the seed,
w_t ∝ w_{t-1} p(y_t | x_t)). Resampling at the start of the step, from the weights of the previous step, is the
order of Chopin & Papaspiliopoulos (2020, *An Introduction to Sequential Monte Carlo*, Alg. 10.1) and of the
`particles` library: the moments reported after an update are those of the weighted particles, which carry less
Monte-Carlo noise than the resampled ones.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from sklearn.base import BaseEstimator

from bench_data.errors import ComputationError
from phm.prognosis.resampling import SCHEMES

__all__ = ["SIRFilter", "as_generator", "weighted_quantile"]


def as_generator(rng: int | np.random.Generator | None) -> np.random.Generator:
    """A `numpy.random.Generator` from a seed or a generator; None means seed 0 (reproducible by default)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None:
        return np.random.default_rng(0)
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise ValueError(f"rng: expected None, an int seed or a numpy.random.Generator, got {type(rng).__name__}")


def weighted_quantile(values: np.ndarray, weights: np.ndarray, q: float | np.ndarray) -> np.ndarray:
    """Quantiles of the weighted empirical distribution, column by column.

    The q-quantile is the smallest value whose cumulative weight reaches q (inverse of the weighted ECDF).

    Parameters
    ----------
    values : ndarray, shape (n,) or (n, d)
    weights : ndarray, shape (n,), normalised
    q : float or array_like of floats in [0, 1]

    Returns
    -------
    ndarray, shape q.shape + (d,) (or q.shape for 1-D `values`)
    """
    qs = np.asarray(q, dtype=float)
    if np.any(~np.isfinite(qs)) or np.any(qs < 0) or np.any(qs > 1):
        raise ValueError("q: every quantile level must be in [0, 1]")
    x = np.asarray(values, dtype=float)
    flat = x.ndim == 1
    x2 = x[:, None] if flat else x
    out = np.empty(qs.shape + (x2.shape[1],))
    for j in range(x2.shape[1]):
        order = np.argsort(x2[:, j], kind="stable")
        cdf = np.cumsum(weights[order])
        cdf /= cdf[-1]
        k = np.searchsorted(cdf, qs - 1e-12, side="left").clip(max=len(cdf) - 1)
        out[..., j] = x2[order[k], j]
    return out[..., 0] if flat else out


class SIRFilter(BaseEstimator):
    """Sequential importance resampling (SIR) particle filter, vectorised over the particles.

    Parameters
    ----------
    transition : callable
        `transition(particles, rng)` -> propagated particles, shape (n_particles, n_states).
    log_likelihood : callable
        `log_likelihood(y, particles)` -> log-likelihoods, shape (n_particles,).
    n_particles : int
        Number of particles.
    resampling : {"systematic", "stratified", "residual", "multinomial"}
        Resampling scheme (`phm.prognosis.resampling`); all are unbiased.
    ess_threshold : float in (0, 1] or None
        None resamples at every step; a fraction resamples only when the effective sample size of the weights
        falls below `ess_threshold * n_particles`.
    rng : int, numpy.random.Generator or None
        Source of every random draw; an int seeds a new generator, None means seed 0.

    Attributes
    ----------
    particles_ : ndarray, shape (n_particles, n_states)
    weights_ : ndarray, shape (n_particles,), normalised
    log_evidence_ : float
        Running log marginal likelihood log p(y_1:t) of the measurements seen.
    n_updates_ : int
    n_resamples_ : int
    resampled_ : bool
        Whether the last `update` resampled.
    rng_ : numpy.random.Generator
    """

    def __init__(
        self,
        transition: Callable[[np.ndarray, np.random.Generator], np.ndarray],
        log_likelihood: Callable[[object, np.ndarray], np.ndarray],
        n_particles: int,
        resampling: str = "systematic",
        ess_threshold: float | None = None,
        rng: int | np.random.Generator | None = None,
    ):
        self.transition = transition
        self.log_likelihood = log_likelihood
        self.n_particles = n_particles
        self.resampling = resampling
        self.ess_threshold = ess_threshold
        self.rng = rng

    # -- set-up -------------------------------------------------------------------------------------------------
    def _validate(self) -> None:
        if not callable(self.transition):
            raise ValueError("transition: expected a callable transition(particles, rng)")
        if not callable(self.log_likelihood):
            raise ValueError("log_likelihood: expected a callable log_likelihood(y, particles)")
        n = self.n_particles
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n_particles: expected a positive integer, got {n!r}")
        if self.resampling not in SCHEMES:
            raise ValueError(f"resampling: expected one of {', '.join(SCHEMES)}, got {self.resampling!r}")
        thr = self.ess_threshold
        if thr is not None and not (isinstance(thr, (int, float)) and 0 < thr <= 1):
            raise ValueError(f"ess_threshold: expected None or a fraction in (0, 1], got {thr!r}")

    def initialize(self, particles: np.ndarray) -> SIRFilter:
        """Start from equally weighted particles (a sample of the prior).

        Parameters
        ----------
        particles : ndarray, shape (n_particles, n_states) or (n_particles,)

        Returns
        -------
        self
        """
        self._validate()
        x = np.array(particles, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[0] != self.n_particles:
            raise ValueError(
                f"particles: expected shape ({self.n_particles}, n_states), got {np.shape(particles)}"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError("particles: every particle must be finite")
        self.rng_ = as_generator(self.rng)
        self._resample = SCHEMES[self.resampling]
        self.particles_ = x
        self.weights_ = np.full(self.n_particles, 1.0 / self.n_particles)
        self._uniform = True
        self.log_evidence_ = 0.0
        self.n_updates_ = 0
        self.n_resamples_ = 0
        self.resampled_ = False
        return self

    def _check_initialized(self) -> None:
        if not hasattr(self, "particles_"):
            raise RuntimeError("SIRFilter: call initialize(particles) first")

    # -- the filter -------------------------------------------------------------------------------------------
    def update(self, y: object) -> SIRFilter:
        """Resample if due, propagate every particle one step, reweight by the likelihood of `y`.

        Returns
        -------
        self
        """
        self._check_initialized()
        n = self.n_particles
        due = not self._uniform and (self.ess_threshold is None or self.ess() < self.ess_threshold * n)
        if due:
            self.particles_ = self.particles_[self._resample(self.weights_, self.rng_)]
            self.n_resamples_ += 1
        self.resampled_ = due
        x = np.asarray(self.transition(self.particles_, self.rng_), dtype=float)
        if x.ndim == 1 and self.particles_.shape[1] == 1:
            x = x[:, None]
        if x.shape != self.particles_.shape:
            raise ValueError(f"transition: returned shape {x.shape}, expected {self.particles_.shape}")
        ll = np.asarray(self.log_likelihood(y, x), dtype=float).reshape(-1)
        if ll.shape != (n,):
            raise ValueError(f"log_likelihood: returned shape {ll.shape}, expected ({n},)")
        top = ll.max()
        if np.isnan(top):  # a NaN log-likelihood counts as zero likelihood
            ll = np.fmax(ll, -np.inf)
            top = ll.max()
        if not np.isfinite(top):
            raise ComputationError("SIRFilter.update: every particle has zero likelihood for this measurement")
        w = np.subtract(ll, top)
        np.exp(w, out=w)
        weighted = not due and not self._uniform  # else the prior weights are uniform, 1/n
        if weighted:
            w *= self.weights_
        total = w.sum()
        if not total > 0:
            raise ComputationError("SIRFilter.update: every particle has zero likelihood for this measurement")
        # log p(y_t | y_1:t-1) = log Σ W_{t-1,i} p(y_t | x_t,i), the weights W normalised
        self.log_evidence_ += float(top + np.log(total if weighted else total / n))
        w /= total
        self.weights_ = w
        self.particles_ = x
        self._uniform = False
        self.n_updates_ += 1
        return self

    def predict(self, n_steps: int, transition: Callable | None = None) -> np.ndarray:
        """Iterate the state model `n_steps` times from the current particles, without measurements.

        The filter itself is left unchanged (only its generator advances); the trajectories keep the current
        `weights_`.

        Parameters
        ----------
        n_steps : int
        transition : callable, optional
            A different transition for the long-term prediction (e.g. with compensated noise); default the
            filter's own.

        Returns
        -------
        ndarray, shape (n_steps, n_particles, n_states)
            The particles after 1, 2, ..., n_steps steps.
        """
        self._check_initialized()
        if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
            raise ValueError(f"n_steps: expected a non-negative integer, got {n_steps!r}")
        step = self.transition if transition is None else transition
        out = np.empty((int(n_steps),) + self.particles_.shape)
        x = self.particles_
        for k in range(int(n_steps)):
            x = np.asarray(step(x, self.rng_), dtype=float).reshape(self.particles_.shape)
            out[k] = x
        return out

    # -- summaries --------------------------------------------------------------------------------------------
    def mean(self) -> np.ndarray:
        """Weighted mean of the particles, shape (n_states,)."""
        self._check_initialized()
        return self.weights_ @ self.particles_

    def var(self) -> np.ndarray:
        """Weighted variance of the particles, shape (n_states,)."""
        self._check_initialized()
        d = self.particles_ - self.mean()
        return self.weights_ @ (d * d)

    def quantile(self, q: float | np.ndarray) -> np.ndarray:
        """Weighted quantiles of each state, shape q.shape + (n_states,)."""
        self._check_initialized()
        return weighted_quantile(self.particles_, self.weights_, q)

    def ess(self) -> float:
        """Effective sample size 1 / Σ w_i² of the current weights (n_particles when they are uniform)."""
        self._check_initialized()
        return float(1.0 / np.dot(self.weights_, self.weights_))
