"""Covariance, confidence intervals and identifiability from the Gauss-Newton Jacobian at the optimum.

Residuals of a dynamic fit are coloured (model and input errors are low-pass), so the textbook covariance
`s^2 (J'J)^-1` is over-confident. We use the sandwich (Newey-West, HAC) estimator
`H^-1 (sum_l w_l Gamma_l) H^-1` with `H = J'J`, `Gamma_l = sum_t g_t g_{t-l}'` over the per-sample scores
`g_t = J_t' r_t` of each run and Bartlett weights `w_l = 1 - l/(L+1)`; the bandwidth L is three times the
lag at which the residual autocorrelation has decayed (first lag below 2/sqrt(n)), so white residuals give back
about `s^2 (J'J)^-1`.
The ratio of the HAC variance to the white-noise one is reported as an effective-sample-size factor.

Identifiability: the singular values of the parameter columns of J (offsets projected out, parameters scaled by
their tolerance) give the rank and condition number. A parameter counts as identifiable when the data pin it to
better than `sigma_ratio` of its production tolerance and its 95 % interval is within `rel_ci` of its value.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from identification.problem import ParameterSpace, Segment

Z95 = 1.959963984540054  # two-sided 95 % quantile of the standard normal


@dataclass(frozen=True)
class Uncertainty:
    names: tuple[str, ...]
    estimate: np.ndarray  # SI
    std: np.ndarray  # SI
    ci95_low: np.ndarray
    ci95_high: np.ndarray
    covariance: np.ndarray  # SI
    correlation: np.ndarray
    std_tolerances: np.ndarray  # std in units of the production tolerance
    identifiable: np.ndarray  # bool
    rank: int
    condition: float
    singular_values: np.ndarray
    hac_lag: int
    variance_inflation: np.ndarray  # HAC variance / white-noise variance, per parameter


def residual_acf(r: np.ndarray, max_lag: int) -> np.ndarray:
    """Normalised autocorrelation of a residual series at lags 0..max_lag (FFT, biased estimator)."""
    r = np.asarray(r, dtype=float) - np.mean(r)
    n = len(r)
    f = np.fft.rfft(r, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[: max_lag + 1]
    return acf / acf[0] if acf[0] > 0 else np.zeros(max_lag + 1)


def bandwidth(r: np.ndarray, segments: Sequence[Segment], cap: float = 0.2) -> int:
    """Lag at which the residual autocorrelation of every (run, channel) series has decayed, maximum over all."""
    lag = 1
    for s in segments:
        x = r[s.start:s.stop]
        n = len(x)
        acf = residual_acf(x, max(1, int(cap * n)))
        below = np.flatnonzero(np.abs(acf) < 2.0 / np.sqrt(n))
        decay = int(below[0]) if len(below) else int(cap * n)
        # Bartlett weights need a window several correlation lengths long not to under-count the long-run
        # variance (with AR(1) phi = 0.9, one decay length recovers ~75 % of it, three ~90 %)
        lag = max(lag, min(3 * decay, int(cap * n)))
    return lag


def hac_meat(J: np.ndarray, r: np.ndarray, segments: Sequence[Segment], lag: int) -> np.ndarray:
    """sum_l w_l (Gamma_l + Gamma_l') over runs, with the scores summed over channels at each time."""
    k = J.shape[1]
    meat = np.zeros((k, k))
    for run in sorted({s.run for s in segments}):
        segs = [s for s in segments if s.run == run]
        G = sum(J[s.start:s.stop] * r[s.start:s.stop, None] for s in segs)
        meat += G.T @ G
        for lg in range(1, min(lag, len(G) - 1) + 1):
            gamma = G[lg:].T @ G[:-lg]
            meat += (1.0 - lg / (lag + 1.0)) * (gamma + gamma.T)
    return meat


def analyse(
    J: np.ndarray,
    r: np.ndarray,
    segments: Sequence[Segment],
    space: ParameterSpace,
    delta: np.ndarray,
    n_prior_rows: int = 0,
    sigma_ratio: float = 0.5,
    rel_ci: float = 0.02,
    rank_tol: float = 1e-6,
    consider: np.ndarray | None = None,
) -> Uncertainty:
    """Uncertainty of the first `len(space.names)` unknowns (the parameters; the rest are nuisance).

    `consider`: residual Jacobian (data rows) with respect to the model parameters that are NOT estimated but
    differ from unit to unit, each column per production tolerance. Their spread enters the covariance as in a
    "consider" analysis: the estimate moves by `G = -H^-1 J' J_c` per tolerance of each, so `G G'` is added.
    Without it an estimate that soaks up an unestimated parameter (e.g. the discharge coefficient taking the
    port-width tolerance) would be given an interval far too narrow for its own true value.
    """
    k = len(space.names)
    n_data = J.shape[0] - n_prior_rows
    Jd, rd = J[:n_data], r[:n_data]
    H = J.T @ J  # includes the prior rows (MAP): the prior is information too
    Hinv = np.linalg.pinv(H, rcond=1e-14)
    lag = bandwidth(rd, segments)
    meat = hac_meat(Jd, rd, segments, lag)
    if n_prior_rows:
        meat = meat + J[n_data:].T @ J[n_data:]
    cov_hac = Hinv @ meat @ Hinv
    dof = max(1, n_data - J.shape[1])
    cov_white = Hinv * float(rd @ rd) / dof
    if consider is not None and consider.shape[1]:
        G = Hinv @ (Jd.T @ consider)
        cov_hac = cov_hac + G @ G.T
    cov_d = 0.5 * (cov_hac[:k, :k] + cov_hac[:k, :k].T)
    var_white = np.diag(cov_white)[:k]
    std_d = np.sqrt(np.maximum(np.diag(cov_d), 0.0))

    # rank and condition of the parameter sensitivities with the nuisance columns projected out
    Jp, Jn = Jd[:, :k], Jd[:, k:]
    if Jn.shape[1]:
        coef, *_ = np.linalg.lstsq(Jn, Jp, rcond=None)
        Jp = Jp - Jn @ coef
    _, sv, vt = np.linalg.svd(Jp, full_matrices=False) if k else (None, np.zeros(0), np.zeros((0, 0)))
    rank = int(np.sum(sv > rank_tol * sv[0])) if k and sv[0] > 0 else 0
    cond = float(sv[0] / sv[-1]) if k and sv[-1] > 0 else float("inf")

    est = space.to_si(delta[:k])
    std = std_d * space.sigma
    cov = cov_d * np.outer(space.sigma, space.sigma)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_d / np.outer(std_d, std_d)
    # a direction the runs do not see at all has infinite variance, not the pseudo-inverse's zero: every
    # parameter that loads on one is undetermined. Unseen are the directions below the rank tolerance of the
    # parameter sensitivities, and those the pseudo-inverse of H dropped (a parameter whose effect is lost in
    # rounding next to the sensor offsets' columns)
    null_load = np.sum(vt[rank:] ** 2, axis=0) if k else np.zeros(0)
    eig, vec = np.linalg.eigh(H)
    dropped = eig <= 1e-14 * max(float(eig[-1]), 1e-300)
    null_load = null_load + np.sum(vec[:k, dropped] ** 2, axis=1)
    std = np.where(null_load > 1e-6, np.inf, std)
    std_d = np.where(null_load > 1e-6, np.inf, std_d)
    rel = Z95 * std / np.maximum(np.abs(est), 1e-300)
    ident = (std_d <= sigma_ratio) & (rel <= rel_ci)
    return Uncertainty(
        names=space.names, estimate=est, std=std, ci95_low=est - Z95 * std, ci95_high=est + Z95 * std,
        covariance=cov, correlation=corr, std_tolerances=std_d, identifiable=ident, rank=rank, condition=cond,
        singular_values=sv, hac_lag=lag,
        variance_inflation=np.diag(cov_d) / np.maximum(var_white, 1e-300),
    )
