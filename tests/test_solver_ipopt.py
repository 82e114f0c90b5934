"""`identification.solver.ipopt_gauss_newton`: IPOPT with the exact Gauss-Newton Hessian, on least-squares
problems with known answers (numpy's and scipy's solvers as the independent references)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.optimize import least_squares, lsq_linear

from bench_data.errors import ComputationError
from identification.solver import NotConvergedError, ipopt_gauss_newton

INF = np.full(4, np.inf)


def _linear():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((200, 4))
    b = A @ np.array([1.0, -2.0, 0.5, 3.0]) + 0.01 * rng.standard_normal(200)

    def fun(x, jac):
        return A @ x - b, (A if jac else None)

    return A, b, fun


def _decay(noise: float = 0.02, fail_above: float = np.inf):
    """Fit y = a exp(-k t): x = (a, k); `fun` raises RuntimeError (as a failed simulation does) for k above
    `fail_above`, and records every point it was asked for."""
    t = np.linspace(0.0, 3.0, 60)
    y = 2.0 * np.exp(-1.3 * t) + noise * np.random.default_rng(1).standard_normal(t.size)
    asked: list[np.ndarray] = []

    def fun(x, jac):
        asked.append(np.array(x))
        a, k = x
        if k > fail_above:
            raise RuntimeError("integrator failed\nIDA_CONV_FAIL")
        e = np.exp(-k * t)
        return a * e - y, (np.column_stack([e, -a * t * e]) if jac else None)

    return fun, asked


def test_linear_least_squares_matches_numpy_lstsq_and_is_silent(capfd):
    A, b, fun = _linear()
    res = ipopt_gauss_newton(fun, np.zeros(4), -INF, INF)
    x_ref = np.linalg.lstsq(A, b, rcond=None)[0]
    assert np.allclose(res.x, x_ref, atol=1e-8)
    assert res.converged and res.status == "converged: Solve_Succeeded"
    assert res.cost == pytest.approx(0.5 * np.sum((A @ x_ref - b) ** 2), rel=1e-12)
    assert np.array_equal(res.jacobian, A)
    assert np.allclose(res.residuals, A @ res.x - b)
    # the Hessian is exact (J'J) on a linear problem: Newton's step lands on the optimum at once, the rest of
    # IPOPT's iterations only drive the barrier parameter down
    assert res.iterations <= 10 and len(res.history) == res.iterations + 1
    assert capfd.readouterr().out == ""


def test_active_bounds_match_scipy_lsq_linear():
    A, b, fun = _linear()
    lo = np.array([-np.inf, -1.5, -np.inf, -np.inf])
    hi = np.array([np.inf, np.inf, np.inf, 2.0])
    res = ipopt_gauss_newton(fun, np.zeros(4), lo, hi)
    ref = lsq_linear(A, b, bounds=(lo, hi), tol=1e-12).x
    assert ref[1] == pytest.approx(-1.5) and ref[3] == pytest.approx(2.0)  # both bounds active
    assert np.allclose(res.x, ref, atol=1e-7)
    assert np.all(res.x >= lo) and np.all(res.x <= hi)


def test_exponential_decay_fit_matches_scipy_least_squares():
    fun, _ = _decay()
    ref = least_squares(lambda x: fun(x, False)[0], [1.0, 0.5], jac=lambda x: fun(x, True)[1], xtol=1e-15,
                        ftol=1e-15, gtol=1e-15).x
    res = ipopt_gauss_newton(fun, np.array([1.0, 0.5]), np.array([0.0, 0.0]), np.array([10.0, 10.0]))
    assert np.allclose(res.x, ref, rtol=1e-7)
    assert abs(ref[0] - 2.0) < 0.05 and abs(ref[1] - 1.3) < 0.05


def test_noise_free_decay_reaches_the_true_parameters():
    fun, _ = _decay(noise=0.0)
    res = ipopt_gauss_newton(fun, np.array([0.5, 3.0]), np.array([0.0, 0.0]), np.array([10.0, 10.0]))
    assert np.allclose(res.x, [2.0, 1.3], rtol=1e-7)
    assert res.cost < 1e-15


def test_a_failed_simulation_at_a_trial_point_shortens_the_step(capfd):
    """Started at (8, 0.05) the Gauss-Newton steps of the decay fit overshoot the optimum's k = 1.309 to beyond
    1.33; the residuals fail there (a RuntimeError, as from the integrator), IPOPT backtracks and still reaches
    the optimum, silently."""
    fun, asked = _decay(fail_above=1.33)
    res = ipopt_gauss_newton(fun, np.array([8.0, 0.05]), np.array([0.0, 0.0]), np.array([10.0, 10.0]))
    assert any(x[1] > 1.33 for x in asked)
    ref = least_squares(lambda x: fun(x, False)[0], [1.0, 0.5], xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    assert np.allclose(res.x, ref, rtol=1e-7)
    captured = capfd.readouterr()
    assert captured.out == "" and captured.err == ""


def test_a_failure_at_the_starting_point_is_a_computation_error():
    fun, _ = _decay(fail_above=2.0)
    with pytest.raises(ComputationError, match=r"^simulation failed at the starting point: IDA_CONV_FAIL$"):
        ipopt_gauss_newton(fun, np.array([1.0, 2.5]), np.array([0.0, 0.0]), np.array([10.0, 10.0]))


def test_one_iteration_is_not_convergence():
    fun, _ = _decay()
    x0, lo, hi = np.array([1.0, 0.5]), np.array([0.0, 0.0]), np.array([10.0, 10.0])
    with pytest.raises(NotConvergedError) as err:
        ipopt_gauss_newton(fun, x0, lo, hi, max_iter=1, names=("a", "k"))
    e = err.value
    assert e.status == "Maximum_Iterations_Exceeded"
    r, _ = fun(e.x, False)
    assert e.cost == pytest.approx(0.5 * float(r @ r), rel=1e-12)
    assert str(e) == (f"parameter fit did not converge (Maximum_Iterations_Exceeded); cost {e.cost:.6g}; last "
                      f"iterate (tolerances from nominal): a={e.x[0]:+.3g}, k={e.x[1]:+.3g}")
    assert re.fullmatch(r"parameter fit did not converge \(Maximum_Iterations_Exceeded\); cost [0-9.]+; last "
                        r"iterate \(tolerances from nominal\): a=\+[0-9.]+, k=\+[0-9.]+", str(e))
    kept = ipopt_gauss_newton(fun, x0, lo, hi, max_iter=1, raise_on_failure=False)
    assert not kept.converged and kept.status == "Maximum_Iterations_Exceeded"
    assert np.array_equal(kept.x, e.x) and kept.iterations == 1


def test_the_hessian_ipopt_is_given_is_gauss_newton():
    """At a point away from the optimum of the decay fit the true Hessian of 0.5||r||^2 differs from J'J by the
    residual-curvature term; the Lagrangian Hessian CasADi hands IPOPT is J'J exactly, the gradient J'r."""
    import casadi as ca

    from identification.solver import _Evaluations, _gauss_newton_cost

    fun, _ = _decay()
    callbacks = _gauss_newton_cost(_Evaluations(fun, 60), 2)
    x = ca.MX.sym("x", 2)
    nlp = ca.nlpsol("s", "ipopt", {"x": x, "f": callbacks[-1](x)}, {"ipopt": {"print_level": 0, "sb": "yes"},
                                                                     "print_time": False})
    xv = np.array([1.7, 0.9])
    r, J = fun(xv, True)
    hess = np.triu(np.array(nlp.get_function("nlp_hess_l")(xv, [], 1.0, [])))
    t = np.linspace(0.0, 3.0, 60)
    curvature = np.array([[0.0, -t @ (r * np.exp(-0.9 * t))], [0.0, 1.7 * (t**2) @ (r * np.exp(-0.9 * t))]])
    assert np.abs(curvature[:, 1]).max() > 0.1 * np.abs(J.T @ J).max()  # the dropped term is not small here
    assert np.allclose(hess, np.triu(J.T @ J), rtol=1e-12, atol=0)
    f, g = nlp.get_function("nlp_grad_f")(xv, [])
    assert float(f) == pytest.approx(0.5 * r @ r, rel=1e-14)
    assert np.allclose(np.array(g).ravel(), J.T @ r, rtol=1e-12)
