"""The 95 % intervals of identification.uncertainty.analyse against textbook least squares (issue 23, item 1).

Oracles: the ordinary-least-squares interval est +- z_0.975 s sqrt((X'X)^-1_jj) computed here with numpy, and
the Monte-Carlo coverage of the intervals over repeated noise draws (a 95 % interval must contain the truth in
about 95 % of the draws).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from identification.problem import ParameterSpace, Segment
from identification.uncertainty import analyse

N = 400
T = np.linspace(0.0, 1.0, N)
X = np.column_stack([np.sin(2 * np.pi * 3 * T), T - 0.5])  # two regressors, well conditioned
TRUE = np.array([1.0, -2.0])
SPACE = ParameterSpace(names=("a", "b"), index=(0, 1), nominal=np.zeros(2), sigma=np.ones(2), units=("-", "-"),
                       lower=np.full(2, -10.0), upper=np.full(2, 10.0))


def _fit(y: np.ndarray):
    x = np.linalg.lstsq(X, y, rcond=None)[0]
    r = X @ x - y  # residual convention of the problems: model - data
    return x, analyse(X, r, [Segment(0, 0, 0, N)], SPACE, x)


def test_white_noise_interval_is_the_textbook_ols_interval():
    """With white residuals the HAC sandwich is the textbook s^2 (X'X)^-1 up to its Bartlett-window
    estimation noise (lags of a white series average to ~0): half-width within 15 % of z s sqrt((X'X)^-1_jj),
    z = 1.95996 from scipy's normal quantile."""
    rng = np.random.default_rng(23)
    y = X @ TRUE + 0.1 * rng.standard_normal(N)
    x, unc = _fit(y)
    r = X @ x - y
    s2 = float(r @ r) / (N - 2)
    half_ols = norm.ppf(0.975) * np.sqrt(s2 * np.diag(np.linalg.inv(X.T @ X)))
    half = (unc.ci95_high - unc.ci95_low) / 2
    np.testing.assert_allclose(half, half_ols, rtol=0.15)
    np.testing.assert_allclose((unc.ci95_high + unc.ci95_low) / 2, x, rtol=1e-12)
    np.testing.assert_allclose(half, norm.ppf(0.975) * unc.std, rtol=1e-9)


def test_ninety_five_percent_intervals_cover_the_truth_about_95_percent_of_the_time():
    """800 noise draws, both parameters pooled (1600 intervals, binomial standard error 0.55 %). The textbook OLS
    interval on the same draws is the paired reference; the HAC interval of a white series is expected ~1 point
    below it (its variance is ~2 % low at n = 400 and the lag sums add estimation noise: 5-95 % of the
    std ratio 0.87-1.10), so coverage in [0.915, 0.975] and within 2 points of OLS. A 0.75x narrower interval
    covers ~86 %, a 1.33x wider one ~99 %: both fail."""
    rng = np.random.default_rng(7)
    hits = ols = 0
    draws = 800
    inv_diag = np.diag(np.linalg.inv(X.T @ X))
    for _ in range(draws):
        y = X @ TRUE + 0.1 * rng.standard_normal(N)
        x, unc = _fit(y)
        r = X @ x - y
        hits += int(np.sum((unc.ci95_low <= TRUE) & (unc.ci95_high >= TRUE)))
        ols += int(np.sum(np.abs(x - TRUE) <= norm.ppf(0.975) * np.sqrt(float(r @ r) / (N - 2) * inv_diag)))
    coverage, coverage_ols = hits / (2 * draws), ols / (2 * draws)
    assert 0.915 <= coverage <= 0.975, coverage
    assert abs(coverage - coverage_ols) <= 0.02, (coverage, coverage_ols)


@pytest.mark.parametrize("scale", [0.01, 1.0])
def test_the_interval_scales_with_the_noise(scale):
    """Same draw scaled: the standard deviation is proportional to the noise level (hand: linear model)."""
    e = np.random.default_rng(3).standard_normal(N)
    _, u1 = _fit(X @ TRUE + 0.1 * e)
    _, u2 = _fit(X @ TRUE + 0.1 * scale * e)
    np.testing.assert_allclose(u2.std, scale * u1.std, rtol=1e-9)
