"""SIRFilter and its resampling schemes against the exact Kalman filter and exact expectations."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone

from phm.prognosis import SIRFilter, multinomial, residual, stratified, systematic
from phm.prognosis.filter import weighted_quantile
from phm.prognosis.resampling import SCHEMES, normalise_weights

SCHEME_NAMES = ["systematic", "stratified", "residual", "multinomial"]

# linear-Gaussian model x[t+1] = A x[t] + B + w, w ~ N(0, Q); y = C x + v, v ~ N(0, R). The state drifts to
# B / (1 - A) = 20, far from zero, so relative errors of the mean are meaningful.
A, B, C, Q, R = 0.95, 1.0, 1.5, 0.3, 0.8
M0, P0 = 5.0, 4.0
STEPS = 300
N = 10_000


def _kalman(ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact posterior mean and variance of the scalar linear-Gaussian model after each measurement."""
    m, p = M0, P0
    means, variances = [], []
    for y in ys:
        m, p = A * m + B, A * A * p + Q
        k = p * C / (C * C * p + R)
        m, p = m + k * (y - C * m), (1 - k * C) * p
        means.append(m)
        variances.append(p)
    return np.array(means), np.array(variances)


def _measurements(seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.normal(M0, np.sqrt(P0))
    ys = []
    for _ in range(STEPS):
        x = A * x + B + rng.normal(0, np.sqrt(Q))
        ys.append(C * x + rng.normal(0, np.sqrt(R)))
    return np.array(ys)


def _transition(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return A * x + B + np.sqrt(Q) * rng.standard_normal(x.shape)


def _log_likelihood(y: float, x: np.ndarray) -> np.ndarray:
    return -0.5 * (y - C * x[:, 0]) ** 2 / R


def _run(scheme: str, ess_threshold: float | None, ys: np.ndarray, seed: int = 7):
    rng = np.random.default_rng(seed)
    pf = SIRFilter(_transition, _log_likelihood, N, resampling=scheme, ess_threshold=ess_threshold, rng=rng)
    pf.initialize(rng.normal(M0, np.sqrt(P0), size=(N, 1)))
    means, variances, resampled = [], [], []
    for y in ys:
        pf.update(y)
        means.append(pf.mean()[0])
        variances.append(pf.var()[0])
        resampled.append(pf.resampled_)
    return pf, np.array(means), np.array(variances), np.array(resampled)


@pytest.mark.parametrize("scheme", SCHEME_NAMES)
def test_posterior_matches_kalman(scheme):
    ys = _measurements()
    km, kv = _kalman(ys)
    pf, pm, pv, resampled = _run(scheme, None, ys)
    assert resampled[1:].all() and not resampled[0]  # every step (the first starts from uniform weights)
    rel_mean = np.abs(pm - km) / np.abs(km)
    rel_var = np.abs(pv - kv) / kv
    assert rel_mean.max() < 0.02  # the bound, at every one of the 300 steps
    # The variance: within the 10 % at 99 % of the steps, its RMS error under 3 %. At the few steps whose
    # innovation is ~2.6 sigma (steps 60 and 91 of this record) the likelihood falls in the prior's tail, the
    # effective sample size drops and the worst-step error measured is 6.5 % (multinomial), 8.4 % (systematic),
    # 11.2 % (stratified), 12.7 % (residual); bounded here at 15 %.
    assert np.mean(rel_var < 0.10) >= 0.99
    assert np.sqrt(np.mean(rel_var**2)) < 0.03
    assert rel_var.max() < 0.15
    # tighter: the mean error stays within 0.15 posterior standard deviations at every step (the Monte-Carlo
    # standard error is ~sd/sqrt(ESS) ~ 0.02 sd; the 2 % bound alone would allow ~0.9 sd here)
    assert (np.abs(pm - km) / np.sqrt(kv)).max() < 0.15
    # the log evidence agrees with the Kalman filter's prediction-error decomposition
    m, p, log_ev = M0, P0, 0.0
    for y in ys:
        m, p = A * m + B, A * A * p + Q
        s = C * C * p + R
        log_ev += -0.5 * (y - C * m) ** 2 / s - 0.5 * np.log(s / R)  # our likelihood omits log(2 pi R)/2
        k = p * C / s
        m, p = m + k * (y - C * m), (1 - k * C) * p
    assert pf.log_evidence_ == pytest.approx(log_ev, abs=1.0)


def test_ess_triggered_resampling_matches_kalman_and_fires_only_below_threshold():
    ys = _measurements(seed=3)
    km, kv = _kalman(ys)
    rng = np.random.default_rng(11)
    pf = SIRFilter(_transition, _log_likelihood, N, ess_threshold=0.5, rng=rng)
    pf.initialize(rng.normal(M0, np.sqrt(P0), size=(N, 1)))
    fired, skipped = 0, 0
    for k, y in enumerate(ys):
        ess_before = pf.ess()
        pf.update(y)
        assert pf.resampled_ == (k > 0 and ess_before < 0.5 * N)
        fired += pf.resampled_
        skipped += not pf.resampled_
        assert abs(pf.mean()[0] - km[k]) / abs(km[k]) < 0.02
        assert abs(pf.var()[0] - kv[k]) / kv[k] < 0.10
    assert fired > 10 and skipped > 10  # both branches taken many times in this run
    assert pf.n_resamples_ == fired


def test_ess_threshold_both_ways():
    """An uninformative measurement never triggers resampling, a sharp one triggers it at every step."""
    rng = np.random.default_rng(5)
    x0 = rng.normal(0, 1, size=(1000, 1))

    def flat(y, x):
        return np.zeros(len(x))

    def sharp(y, x):
        return -0.5 * (y - x[:, 0]) ** 2 / 1e-4

    def walk(x, g):
        return x + 0.1 * g.standard_normal(x.shape)

    never = SIRFilter(walk, flat, 1000, ess_threshold=0.5, rng=1).initialize(x0)
    always = SIRFilter(walk, sharp, 1000, ess_threshold=0.5, rng=1).initialize(x0)
    for _ in range(20):
        never.update(0.0)
        always.update(0.0)
    assert never.n_resamples_ == 0 and never.ess() == pytest.approx(1000)
    assert always.n_resamples_ == 19  # every update but the first, which starts from uniform weights


def _count_z_scores(scheme, w: np.ndarray, draws: int, seed: int) -> np.ndarray:
    """t-statistics of the mean resampled count of each particle against N·w.

    The variance of the count is estimated from the draws, but never below frac(N w)(1 - frac(N w)), the least
    variance an integer-valued count with mean N·w can have (so a rarely drawn particle does not divide by 0).
    """
    rng = np.random.default_rng(seed)
    n = w.size
    counts = np.empty((draws, n))
    for d in range(draws):
        counts[d] = np.bincount(scheme(w, rng), minlength=n)
    frac = n * w - np.floor(n * w)
    var = np.maximum(counts.var(0, ddof=1), frac * (1 - frac))
    diff = counts.mean(0) - n * w
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(var > 0, diff / np.sqrt(var / draws), np.where(np.abs(diff) < 1e-9, 0.0, np.inf))


# weights with tiny, ordinary and dominant particles, some N·w integer, some not
_W = normalise_weights(np.r_[np.random.default_rng(0).dirichlet(np.full(37, 0.3)), 0.0, 1e-6, 0.25])


@pytest.mark.parametrize("scheme", SCHEME_NAMES)
def test_resampled_counts_are_unbiased(scheme):
    # Under unbiasedness each z is ~N(0, 1) (central limit theorem over 4000 independent draws). |z| < 4.5 for
    # all 40 particles of each of the 4 schemes has a family-wise false-alarm probability of
    # 160 * 6.8e-6 ~ 1e-3; the test below shows a biased scheme is rejected by a wide margin.
    z = _count_z_scores(SCHEMES[scheme], _W, 4000, seed=21)
    assert np.abs(z).max() < 4.5
    idx = SCHEMES[scheme](_W, np.random.default_rng(0))
    assert idx.shape == (_W.size,) and np.all(np.diff(idx) >= 0)  # N sorted ancestor indices
    assert not np.any(idx == 37)  # a zero weight is never drawn


def test_count_statistic_rejects_a_biased_scheme():
    """filterpy's residual_resample (ProgPy's default) normalises w - floor(N w) instead of N w - floor(N w)."""

    def biased_residual(weights, rng):
        n = weights.size
        copies = np.floor(n * weights).astype(int)
        rest = weights - copies
        rest = np.clip(rest, 0, None)
        extra = np.searchsorted(np.cumsum(rest / rest.sum()), rng.random(n - copies.sum()))
        return np.sort(np.r_[np.repeat(np.arange(n), copies), extra.clip(max=n - 1)])

    z = _count_z_scores(biased_residual, _W, 4000, seed=21)
    assert np.abs(z).max() > 10


def test_scheme_details():
    w = np.array([0.5, 0.25, 0.25, 0.0])
    rng = np.random.default_rng(0)
    # residual: N·w = (2, 1, 1, 0) are integers, nothing is left to chance
    assert residual(w, rng).tolist() == [0, 0, 1, 2]
    # systematic and stratified give each particle floor(N w) or ceil(N w) copies... systematic always
    for _ in range(50):
        c = np.bincount(systematic(np.array([0.3, 0.7]), rng), minlength=2)
        assert c.tolist() in ([0, 2], [1, 1])
    assert multinomial(np.array([0.0, 1.0]), rng).tolist() == [1, 1]
    assert stratified(np.array([2.0, 2.0]), rng).tolist() == [0, 1]  # unnormalised weights are accepted
    with pytest.raises(ValueError, match=r"^weights: every weight must be finite and non-negative$"):
        systematic(np.array([0.5, -0.1]), rng)
    with pytest.raises(ValueError, match=r"^weights: the weights sum to zero$"):
        systematic(np.zeros(3), rng)
    with pytest.raises(ValueError, match=r"^weights: expected a non-empty 1-D array, got shape \(2, 2\)$"):
        systematic(np.ones((2, 2)), rng)


def test_two_state_model_matches_kalman():
    """A constant-velocity model (position, rate) measured in position only."""
    F = np.array([[1.0, 1.0], [0.0, 1.0]])
    Qm = np.diag([0.05, 0.01])
    Rm = 1.0
    rng = np.random.default_rng(2)
    x = np.array([10.0, 0.5])
    ys = []
    for _ in range(100):
        x = F @ x + rng.multivariate_normal([0, 0], Qm)
        ys.append(x[0] + rng.normal(0, 1))
    m, P = np.array([10.0, 0.5]), np.diag([1.0, 0.1])
    L = np.linalg.cholesky(Qm)
    pf = SIRFilter(lambda p, g: p @ F.T + g.standard_normal(p.shape) @ L.T,
                   lambda y, p: -0.5 * (y - p[:, 0]) ** 2 / Rm, N, resampling="stratified", rng=3)
    pf.initialize(np.random.default_rng(4).multivariate_normal(m, P, size=N))
    for y in ys:
        m, P = F @ m, F @ P @ F.T + Qm
        K = P[:, 0] / (P[0, 0] + Rm)
        m, P = m + K * (y - m[0]), P - np.outer(K, P[0])
        pf.update(y)
        assert np.all(np.abs(pf.mean() - m) < 0.1 * np.sqrt(np.diag(P)))
        assert np.all(np.abs(pf.var() - np.diag(P)) / np.diag(P) < 0.10)


def test_summaries_predict_and_contract():
    rng = np.random.default_rng(0)
    x0 = rng.normal(3.0, 2.0, size=(N, 1))
    pf = SIRFilter(_transition, _log_likelihood, N, rng=9).initialize(x0)
    assert pf.ess() == pytest.approx(N)
    np.testing.assert_allclose(pf.mean(), x0.mean(0))
    np.testing.assert_allclose(pf.var(), x0.var(0))
    # uniform weights: the quantile is numpy's inverse-CDF quantile
    q = np.array([0.05, 0.5, 0.95])
    np.testing.assert_allclose(pf.quantile(q)[:, 0], np.quantile(x0[:, 0], q, method="inverted_cdf"))
    # weighted: weights (0.1, 0.2, 0.7) on values (3, 1, 2): ECDF 1->0.2, 2->0.9, 3->1
    got = weighted_quantile(np.array([3.0, 1.0, 2.0]), np.array([0.1, 0.2, 0.7]), [0.1, 0.2, 0.5, 0.95])
    assert got.tolist() == [1.0, 1.0, 2.0, 3.0]
    # predict: 50 noiseless-in-mean steps of the AR(1) model from the current cloud; the filter is unchanged
    before = pf.particles_.copy()
    traj = pf.predict(50)
    assert traj.shape == (50, N, 1)
    np.testing.assert_array_equal(pf.particles_, before)
    mean_50 = A**50 * 3.0 + B * (1 - A**50) / (1 - A)
    var_50 = A**100 * 4.0 + Q * (1 - A**100) / (1 - A**2)
    assert traj[-1, :, 0].mean() == pytest.approx(mean_50, abs=4 * np.sqrt(var_50 / N))
    assert traj[-1, :, 0].var() == pytest.approx(var_50, rel=0.05)
    # scikit-learn's contract: parameters unchanged, clone works
    c = clone(SIRFilter(_transition, _log_likelihood, 100, resampling="residual", ess_threshold=0.3, rng=4))
    assert c.get_params()["resampling"] == "residual" and c.get_params()["ess_threshold"] == 0.3


def test_bad_input():
    with pytest.raises(ValueError, match=r"^resampling: expected one of systematic, stratified, residual, "
                                         r"multinomial, got 'bogus'$"):
        SIRFilter(_transition, _log_likelihood, 10, resampling="bogus").initialize(np.zeros(10))
    with pytest.raises(ValueError, match=r"^ess_threshold: expected None or a fraction in \(0, 1\], got 1.5$"):
        SIRFilter(_transition, _log_likelihood, 10, ess_threshold=1.5).initialize(np.zeros(10))
    with pytest.raises(ValueError, match=r"^particles: expected shape \(10, n_states\), got \(9,\)$"):
        SIRFilter(_transition, _log_likelihood, 10).initialize(np.zeros(9))
    with pytest.raises(RuntimeError, match=r"^SIRFilter: call initialize\(particles\) first$"):
        SIRFilter(_transition, _log_likelihood, 10).update(1.0)
    from bench_data.errors import ComputationError

    pf = SIRFilter(_transition, lambda y, x: np.full(len(x), -np.inf), 10).initialize(np.zeros(10))
    with pytest.raises(ComputationError, match="every particle has zero likelihood"):
        pf.update(1.0)
