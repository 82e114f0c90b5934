"""The degradation (state) model of the prognosis: time-dependent linear, tuned online by RLS (seed §5.2).

The fault severity x (internal leakage, L/min at 270 bar) advances over a step of Δt flight hours as

    x[k+1] = x[k] + φ(x[k], t[k], Δt)ᵀ θ + σ_k ε,   ε ~ N(0, 1),

with the regressors φ of `growth`:

- "constant": φ = (Δt,), a constant rate θ₀ (per flight hour);
- "time":     φ = (Δt, (t - t₀) Δt / 100 FH), a rate that changes linearly with time (the seed's "time-dependent
  linear model");
- "state":    φ = (Δt, x Δt), a rate that grows with the severity (exponential growth).

θ is re-estimated after every filter update by `RecursiveLeastSquares` (forgetting factor) on the filter's own
estimates: the pair (φ(x̂[k-1], t[k-1], Δt), x̂[k] - x̂[k-1]). σ_k² is, as the seed puts it, the variance of the
state estimate about the model's noiseless output: Σ w_i (x_i[k] - x̄[k])² with x̄[k] = x̂[k-1] + φ(x̂[k-1])ᵀ θ,
carried per flight hour (q = σ²/Δt) to the next step. It is the sum of the posterior variance v_k of the estimate
and the squared miss b_k = (x̂[k] - x̄[k])² of the model.
"""

from __future__ import annotations

import numpy as np

from phm.prognosis.rls import RecursiveLeastSquares

__all__ = ["GROWTHS", "RLSDegradationModel"]

GROWTHS = ("constant", "time", "state")
TIME_SCALE_FH = 100.0  # scales the time regressor so that θ₁ is of the order of θ₀ (conditioning of RLS)


class RLSDegradationModel:
    """Severity model x[k+1] = x[k] + φᵀθ + σ ε with θ tuned by RLS and σ re-estimated at every step.

    Parameters
    ----------
    forgetting : float in (0, 1]
        RLS forgetting factor (memory of about 1 / (1 - forgetting) steps).
    growth : {"constant", "time", "state"}
        The regressors (see the module docstring).
    delta : float
        Initial RLS covariance scale.
    x_min : float
        Severity floor (a leakage is non-negative).

    Attributes (after `start`)
    --------------------------
    rls_ : RecursiveLeastSquares
    q_ : float
        Process-noise variance per unit time, σ_k² / Δt_k, of the last step.
    q_model_ : float
        The model-error part of the process noise per unit time: the exponentially weighted mean (weight
        max(1 - forgetting, 1 / steps)) of (b_k - v_k - v_{k-1}) / Δt_k, floored at 0, b_k the squared miss and
        v_k, v_{k-1} the posterior variances at both ends of the step: what the compensated long-term prediction
        propagates.
    var_post_ : float
        Posterior variance of the last estimate.
    x_hat_, t_ : float
        The last estimate and its time.
    dt_ : float
        The step the next `transition` makes.
    """

    def __init__(self, forgetting: float = 0.9, growth: str = "constant", delta: float = 1e2, x_min: float = 0.0):
        self.forgetting = forgetting
        self.growth = growth
        self.delta = delta
        self.x_min = x_min

    def start(self, x0: float, var0: float, t0: float, dt0: float, coef_init: np.ndarray | None = None):
        """Begin at estimate `x0` (variance `var0`) at time `t0`; `dt0` is a typical step. Returns self."""
        if self.growth not in GROWTHS:
            raise ValueError(f"growth: expected one of {', '.join(GROWTHS)}, got {self.growth!r}")
        if not dt0 > 0:
            raise ValueError(f"dt0: expected a positive step, got {dt0!r}")
        n = 1 if self.growth == "constant" else 2
        self.rls_ = RecursiveLeastSquares(forgetting=self.forgetting, delta=self.delta, coef_init=coef_init)
        self.rls_.partial_fit(np.zeros((0, n)), np.zeros(0))
        self.t0_ = float(t0)
        self.x_hat_ = float(x0)
        self.t_ = float(t0)
        self.dt_ = float(dt0)
        self.q_ = float(var0) / float(dt0)
        self.q_model_ = 0.0
        self._q_model_avg = 0.0
        self.var_post_ = float(var0)
        self.n_steps_ = 0
        return self

    # -- the model ---------------------------------------------------------------------------------------------
    def regressors(self, x: np.ndarray, t: float | np.ndarray, dt: float) -> np.ndarray:
        """φ(x, t, Δt), shape x.shape + (n_params,)."""
        x = np.asarray(x, dtype=float)
        if x.ndim == 0 and np.ndim(t) == 0:  # one point (the filter's hot path): no broadcasting
            dt = float(dt)
            if self.growth == "constant":
                return np.array([dt])
            s = (float(t) - self.t0_) / TIME_SCALE_FH if self.growth == "time" else float(x)
            return np.array([dt, s * dt])
        ones = np.full(x.shape, float(dt))
        if self.growth == "constant":
            return ones[..., None]
        if self.growth == "time":
            tt = np.broadcast_to((np.asarray(t, dtype=float) - self.t0_) / TIME_SCALE_FH, x.shape)
            return np.stack([ones, tt * dt], axis=-1)
        return np.stack([ones, x * dt], axis=-1)

    def noiseless(self, x: np.ndarray, t: float | np.ndarray, dt: float, coef: np.ndarray | None = None):
        """x + φ(x, t, Δt)ᵀ θ (θ per row when `coef` has shape x.shape + (n_params,))."""
        theta = self.rls_.coef_ if coef is None else coef
        x = np.asarray(x, dtype=float)
        if np.ndim(theta) == 1 and np.ndim(t) == 0 and (self.growth != "state" or x.ndim == 0):
            # the increment is the same for every particle: one scalar (the filter's hot path)
            inc = float(self.regressors(x if x.ndim == 0 else np.zeros(()), t, dt) @ theta)
        else:
            phi = self.regressors(x, t, dt)
            inc = phi @ theta if np.ndim(theta) == 1 else np.einsum("...p,...p->...", phi, theta)
        return np.maximum(x + inc, self.x_min)

    def set_step(self, dt: float) -> None:
        """The step (time units) the next `transition` makes."""
        if not dt > 0:
            raise ValueError(f"dt: expected a positive step, got {dt!r}")
        self.dt_ = float(dt)

    def transition(self, particles: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One step of Δt = `dt_` for every particle (shape (n, 1)), with noise of variance q Δt."""
        x = particles[:, 0]
        sd = np.sqrt(max(self.q_, 0.0) * self.dt_)
        theta = self.rls_.coef_
        if self.growth == "state":
            mean = x + self.dt_ * (theta[0] + theta[1] * x)
        else:
            mean = x + float(self.regressors(np.zeros(()), self.t_, self.dt_) @ theta)
        out = rng.standard_normal(x.shape)
        out *= sd
        out += mean
        np.maximum(out, self.x_min, out=out)
        return out[:, None]

    def observe(self, particles: np.ndarray, weights: np.ndarray, t: float) -> None:
        """After a filter update at time `t`: re-estimate σ² and tune θ by one RLS step on the new estimate."""
        x = particles[:, 0]
        dt = float(t) - self.t_
        if not dt > 0:
            raise ValueError(f"t: expected a time after {self.t_:g}, got {t!r}")
        x_hat = float(weights @ x)
        out = float(self.noiseless(np.asarray(self.x_hat_), self.t_, dt))
        d = x - x_hat
        var_post = float(weights @ (d * d))
        miss2 = (x_hat - out) ** 2
        sigma2 = var_post + miss2  # Σ w (x - out)², the spread about the noiseless output
        self.q_ = sigma2 / dt
        # the miss x̂[k] - x̄[k] holds the estimation errors of both ends of the step (variances v_k, v_k-1);
        # what is left is the model's own error, the noise a long-term prediction must propagate
        a = max(1.0 - float(self.forgetting), 1.0 / (self.n_steps_ + 1))
        self._q_model_avg = (1 - a) * self._q_model_avg + a * (miss2 - var_post - self.var_post_) / dt
        self.q_model_ = max(self._q_model_avg, 0.0)
        self.var_post_ = var_post
        self.rls_.update_one(self.regressors(np.asarray(self.x_hat_), self.t_, dt), x_hat - self.x_hat_)
        self.x_hat_, self.t_ = x_hat, float(t)
        self.n_steps_ += 1
