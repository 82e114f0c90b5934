"""DOE analysis against hand-computed effects, an analytic quadratic and analytic Sobol indices."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from bench_data.errors import BadInputError
from workbench.doe import designs, make_factor
from workbench.doe.analysis import (
    factorial_effects,
    main_effects,
    response_surface,
    sobol_given_data,
    sobol_indices,
    sobol_saltelli,
)


def test_two_level_effects_equal_the_hand_computed_high_minus_low():
    # 2^2 design in coded units, y = 3 + 2a - b + 0.5ab at (a, b) = (-1,-1), (-1,1), (1,-1), (1,1):
    rows = list(itertools.product([-1, 1], [-1, 1]))
    y = [3 + 2 * a - b + 0.5 * a * b for a, b in rows]
    assert y == [2.5, -0.5, 5.5, 4.5]
    t = pd.DataFrame({"a": [r[0] for r in rows], "b": [r[1] for r in rows], "y": y})
    eff = factorial_effects(t, ["a", "b"], "y").effects()
    # effect a = mean(y | a=+1) - mean(y | a=-1) = (5.5 + 4.5)/2 - (2.5 - 0.5)/2 = 4
    # effect b = (-0.5 + 4.5)/2 - (2.5 + 5.5)/2 = -2;  effect ab = (2.5 + 4.5)/2 - (-0.5 + 5.5)/2 = 1
    assert eff == {"a": pytest.approx(4.0), "b": pytest.approx(-2.0), "a:b": pytest.approx(1.0)}
    me = main_effects(t, ["a", "b"], "y")
    assert me == [{"factor": "a", "level": -1, "mean": 1.0, "count": 2},
                  {"factor": "a", "level": 1, "mean": 5.0, "count": 2},
                  {"factor": "b", "level": -1, "mean": 4.0, "count": 2},
                  {"factor": "b", "level": 1, "mean": 2.0, "count": 2}]


def test_effects_in_engineering_units_use_the_factor_span():
    # supply 85..100 %, y linear in supply: 0.1 per % -> effect over the span = 1.5
    t = pd.DataFrame({"supply": [85.0, 100.0, 85.0, 100.0], "load": [0.0, 0.0, 60.0, 60.0]})
    t["y"] = 0.1 * t["supply"] + 0.0 * t["load"]
    eff = factorial_effects(t, ["supply", "load"], "y").effects()
    assert eff["supply"] == pytest.approx(1.5) and eff["load"] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(BadInputError,
                       match=r"^y: 3 finite points cannot determine the 4 terms of the interaction model$"):
        factorial_effects(t.assign(y=[1.0, np.nan, 2.0, 3.0]), ["supply", "load"], "y")


def test_quadratic_surface_recovers_an_analytic_minimum_on_a_ccd():
    fs = [make_factor("supply", unit="%", low=85, high=100), make_factor("load", unit="%", low=0, high=60)]
    d = designs.central_composite(fs, face="ccc", alpha="rotatable")
    c = designs.coded_matrix(d)
    y = 1.0 + (c[:, 0] - 0.3) ** 2 + 2.0 * (c[:, 1] + 0.2) ** 2 + 0.5 * (c[:, 0] - 0.3) * (c[:, 1] + 0.2)
    t = pd.DataFrame(d.records()).assign(y=y)
    rs = response_surface(t, ["supply", "load"], "y", {"supply": (85, 100), "load": (0, 60)})
    assert rs.kind == "minimum" and rs.model.r2 == pytest.approx(1.0)
    np.testing.assert_allclose(rs.stationary_coded, [0.3, -0.2], atol=1e-9)
    assert rs.stationary["supply"] == pytest.approx(92.5 + 0.3 * 7.5)
    assert rs.stationary["load"] == pytest.approx(30 - 0.2 * 30)
    assert rs.stationary_value == pytest.approx(1.0)
    saddle = response_surface(t.assign(y=c[:, 0] ** 2 - c[:, 1] ** 2), ["supply", "load"], "y")
    assert saddle.kind == "saddle"


def test_saltelli_indices_match_the_analytic_values():
    rng = np.random.default_rng(0)
    fs = [make_factor("supply", unit="%", low=85, high=100), make_factor("load", unit="%", low=0, high=60),
          make_factor("temperature", unit="degC", low=20, high=60)]
    n = 512
    d = designs.saltelli(fs, n, rng)
    u = 2 * d.coded - 1  # U(-1, 1) inputs
    # additive: y = 2 x1 + x2 (x3 inert): S1 = ST = 4/5, 1/5, 0
    s1, st = sobol_saltelli(2 * u[:, 0] + u[:, 1], n, 3)
    np.testing.assert_allclose(s1, [0.8, 0.2, 0.0], atol=0.05)
    np.testing.assert_allclose(st, [0.8, 0.2, 0.0], atol=0.05)
    # pure interaction: y = x1 x2: no first-order effect, total 1 for x1 and x2
    s1, st = sobol_saltelli(u[:, 0] * u[:, 1], n, 3)
    np.testing.assert_allclose(s1, [0.0, 0.0, 0.0], atol=0.1)  # the estimator scatters ~1/sqrt(n)
    np.testing.assert_allclose(st, [1.0, 1.0, 0.0], atol=0.08)
    rows = sobol_indices(pd.DataFrame({"y": 2 * u[:, 0] + u[:, 1]}), ["supply", "load", "temperature"], "y",
                         "saltelli", n)
    assert [r["factor"] for r in rows] == ["supply", "load", "temperature"] and rows[0]["S1"] == pytest.approx(
        0.8, abs=0.05)
    with pytest.raises(BadInputError, match="need every point finite"):
        sobol_saltelli(np.r_[np.nan, np.ones(n * 5 - 1)], n, 3)


def test_given_data_first_order_indices_on_a_latin_hypercube():
    fs = [make_factor("supply", unit="%", low=85, high=100), make_factor("load", unit="%", low=0, high=60)]
    d = designs.latin_hypercube(fs, 400, np.random.default_rng(1))
    u = 2 * d.coded - 1
    s1 = sobol_given_data(u, 3 * u[:, 0] + u[:, 1])
    np.testing.assert_allclose(s1, [0.9, 0.1], atol=0.06)
    inert = sobol_given_data(u, u[:, 0])
    assert inert[0] > 0.95 and abs(inert[1]) < 0.05
    # pure noise: every index near zero once the binning's chance variance is taken out
    noise = sobol_given_data(u, np.random.default_rng(2).standard_normal(400))
    assert np.all(np.abs(noise) < 0.05)
