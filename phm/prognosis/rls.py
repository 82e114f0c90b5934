"""Recursive least squares with a forgetting factor, as an estimator-like object.

For the linear model y_k = φ_kᵀ θ + e_k, each new pair (φ_k, y_k) updates (Ljung & Söderström 1983; Haykin,
*Adaptive Filter Theory*, ch. 10)

    g = P φ / (λ + φᵀ P φ),   θ ← θ + g (y - φᵀ θ),   P ← (P - g φᵀ P) / λ,

so that θ minimises Σ λ^(k-j) (y_j - φ_jᵀ θ)² over the data seen: the forgetting factor λ in (0, 1] discounts old
data with a memory of about 1 / (1 - λ) samples, and the estimate follows parameters that drift. The residual
variance is the same exponentially weighted mean of the squared recursive residuals e_k² λ / (λ + φᵀ P φ) (the
a-priori errors scaled by their predictive variance: with λ = 1 and a vague prior they are independent with the
noise variance, Brown, Durbin & Evans 1975); `noise_var_ * P_` approximates the covariance of `coef_`.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator

__all__ = ["RecursiveLeastSquares"]


class RecursiveLeastSquares(BaseEstimator):
    """Exponentially weighted recursive least squares.

    Parameters
    ----------
    forgetting : float in (0, 1]
        Forgetting factor λ (1: ordinary least squares on all the data).
    delta : float > 0
        Initial P = delta · I: a large value is a vague prior on the coefficients.
    coef_init : array_like, optional
        Initial coefficients (default zeros).

    Attributes
    ----------
    coef_ : ndarray, shape (n_features,)
    P_ : ndarray, shape (n_features, n_features)
        The (unscaled) inverse of the weighted information matrix.
    noise_var_ : float
        Exponentially weighted mean squared recursive residual (NaN before the first update).
    n_updates_ : int
    """

    def __init__(self, forgetting: float = 0.98, delta: float = 1e4, coef_init: np.ndarray | None = None):
        self.forgetting = forgetting
        self.delta = delta
        self.coef_init = coef_init

    def _start(self, n_features: int) -> None:
        lam = self.forgetting
        if isinstance(lam, bool) or not isinstance(lam, (int, float)) or not 0 < lam <= 1:
            raise ValueError(f"forgetting: expected a factor in (0, 1], got {lam!r}")
        if isinstance(self.delta, bool) or not isinstance(self.delta, (int, float)) or not self.delta > 0:
            raise ValueError(f"delta: expected a positive number, got {self.delta!r}")
        if self.coef_init is None:
            coef = np.zeros(n_features)
        else:
            coef = np.array(self.coef_init, dtype=float).reshape(-1)
            if coef.shape != (n_features,):
                raise ValueError(f"coef_init: expected {n_features} coefficients, got {coef.size}")
        self.coef_ = coef
        self.P_ = float(self.delta) * np.eye(n_features)
        self.n_features_in_ = n_features
        self.noise_var_ = float("nan")
        self._sum_w = 0.0
        self._sum_e2 = 0.0
        self.n_updates_ = 0

    @staticmethod
    def _arrays(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Xa = np.asarray(X, dtype=float)
        if Xa.ndim == 1:
            Xa = Xa[None, :]
        ya = np.asarray(y, dtype=float).reshape(-1)
        if Xa.ndim != 2 or Xa.shape[0] != ya.size:
            raise ValueError(f"X, y: expected X of shape (n, n_features) and y of shape (n,), got {np.shape(X)} "
                             f"and {np.shape(y)}")
        if not (np.all(np.isfinite(Xa)) and np.all(np.isfinite(ya))):
            raise ValueError("X, y: every value must be finite")
        return Xa, ya

    def fit(self, X: np.ndarray, y: np.ndarray) -> RecursiveLeastSquares:
        """Start afresh and run the recursion over the rows of `X` and `y` in order; returns self."""
        Xa, ya = self._arrays(X, y)
        self._start(Xa.shape[1])
        return self._run(Xa, ya)

    def partial_fit(self, X: np.ndarray, y: np.ndarray) -> RecursiveLeastSquares:
        """Continue the recursion with more rows (starts it on the first call); returns self."""
        Xa, ya = self._arrays(X, y)
        if not hasattr(self, "coef_"):
            self._start(Xa.shape[1])
        elif Xa.shape[1] != self.n_features_in_:
            raise ValueError(f"X: expected {self.n_features_in_} features, got {Xa.shape[1]}")
        return self._run(Xa, ya)

    def update_one(self, phi: np.ndarray, target: float) -> RecursiveLeastSquares:
        """One step of the recursion for a regressor vector `phi` (n_features,) and its target, unchecked (the
        state model's per-flight path; `partial_fit` validates its input)."""
        return self._run(np.asarray(phi, dtype=float)[None, :], np.array([float(target)]))

    def _run(self, X: np.ndarray, y: np.ndarray) -> RecursiveLeastSquares:
        lam = float(self.forgetting)
        theta, P = self.coef_, self.P_
        for phi, target in zip(X, y, strict=True):
            Pphi = P @ phi
            denom = lam + phi @ Pphi
            gain = Pphi / denom
            e = target - phi @ theta  # a-priori error
            theta = theta + gain * e
            P = (P - np.outer(gain, Pphi)) / lam
            P = 0.5 * (P + P.T)  # keep it symmetric against rounding
            self._sum_w = lam * self._sum_w + 1.0
            self._sum_e2 = lam * self._sum_e2 + e * e * lam / denom
            self.n_updates_ += 1
        self.coef_, self.P_ = theta, P
        if self.n_updates_:
            self.noise_var_ = self._sum_e2 / self._sum_w
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        """φᵀ θ for each row of `X`."""
        if not hasattr(self, "coef_"):
            raise RuntimeError("RecursiveLeastSquares: call fit or partial_fit first")
        return np.asarray(X, dtype=float) @ self.coef_

    def coef_cov(self) -> np.ndarray:
        """Approximate covariance of `coef_`: noise_var_ · P_ (zero before any residual is seen)."""
        if not hasattr(self, "coef_"):
            raise RuntimeError("RecursiveLeastSquares: call fit or partial_fit first")
        s2 = self.noise_var_ if np.isfinite(self.noise_var_) else 0.0
        return s2 * self.P_
