"""`phm.classification.LinearSVMQP` against libsvm (`SVC(kernel="linear")`) and the scikit-learn contract."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from sklearn.utils.estimator_checks import parametrize_with_checks

from bench_data.errors import BadInputError, ComputationError
from phm.classification import LinearSVMQP

RTOL = 1e-4  # the agreement target, element-wise relative on coef_ and intercept_
SVC_TOL = 1e-10  # libsvm's stopping tolerance, tight so that SVC is the reference optimum


def _blobs(rng: np.random.Generator, n_per_class: int, centres: np.ndarray, scale: float = 1.0):
    X = np.vstack([c + scale * rng.standard_normal((n_per_class, centres.shape[1])) for c in centres])
    y = np.repeat(np.arange(len(centres)), n_per_class)
    return X, y


def _assert_same_model(model, coef, intercept, X, reference_predict):
    np.testing.assert_allclose(model.coef_, coef, rtol=RTOL, atol=0)
    np.testing.assert_allclose(model.intercept_, intercept, rtol=RTOL, atol=0)
    np.testing.assert_array_equal(model.predict(X), reference_predict)


@pytest.mark.parametrize(("solver", "formulation"), [("clarabel", "primal"), ("clarabel", "dual"),
                                                     ("osqp", "primal")])
def test_two_classes_agree_with_libsvm(solver, formulation):
    rng = np.random.default_rng(1)
    # overlapping classes (many margin violators, free and bounded support vectors), every coefficient well away
    # from zero so that an element-wise relative tolerance is meaningful
    X, y = _blobs(rng, 150, np.array([[0.0, 0.0, 0.0, 0.0], [1.0, -0.8, 0.6, 1.2]]))
    for C in (0.1, 1.0, 10.0):
        ref = SVC(kernel="linear", C=C, tol=SVC_TOL).fit(X, y)
        model = LinearSVMQP(C=C, solver=solver, formulation=formulation).fit(X, y)
        assert model.formulation_ == formulation and model.solver_status_ == ["optimal"]
        _assert_same_model(model, ref.coef_, ref.intercept_, X, ref.predict(X))
        np.testing.assert_allclose(model.decision_function(X), ref.decision_function(X), rtol=RTOL,
                                   atol=RTOL * np.abs(ref.decision_function(X)).max())


def test_several_classes_agree_with_one_vs_rest_of_two_class_libsvm():
    rng = np.random.default_rng(2)
    centres = np.array([[0.0, 0.0, 0.0], [2.0, 0.5, -0.5], [-0.5, 2.0, 1.0], [1.0, -1.5, 2.0]])
    X, y = _blobs(rng, 80, centres, scale=0.9)
    labels = np.array(["healthy", "internal_leakage", "magnets", "lvdt_short"])[y]
    model = LinearSVMQP(C=2.0).fit(X, labels)
    np.testing.assert_array_equal(model.classes_, np.sort(np.unique(labels)))
    coefs, intercepts = [], []
    for cls in model.classes_:
        ref = SVC(kernel="linear", C=2.0, tol=SVC_TOL).fit(X, (labels == cls).astype(int))
        coefs.append(ref.coef_[0])
        intercepts.append(ref.intercept_[0])
    coefs, intercepts = np.array(coefs), np.array(intercepts)
    predicted = model.classes_[np.argmax(X @ coefs.T + intercepts, axis=1)]
    _assert_same_model(model, coefs, intercepts, X, predicted)
    assert model.coef_.shape == (4, 3) and model.decision_function(X).shape == (len(X), 4)
    assert len(model.solver_status_) == 4 and set(model.solver_status_) == {"optimal"}


def test_sample_weights_agree_with_libsvm():
    rng = np.random.default_rng(3)
    X, y = _blobs(rng, 60, np.array([[0.0, 0.0], [1.5, 1.0]]))
    weight = rng.uniform(0.2, 3.0, len(y))
    ref = SVC(kernel="linear", C=0.5, tol=SVC_TOL).fit(X, y, sample_weight=weight)
    model = LinearSVMQP(C=0.5).fit(X, y, sample_weight=weight)
    _assert_same_model(model, ref.coef_, ref.intercept_, X, ref.predict(X))


def test_auto_is_the_dual_and_solves_wide_data_too():
    rng = np.random.default_rng(4)
    X, y = _blobs(rng, 10, np.array([np.zeros(30), np.full(30, 0.4)]))  # 20 samples, 30 features
    wide = LinearSVMQP().fit(X, y)
    assert wide.formulation_ == "dual"
    ref = SVC(kernel="linear", C=1.0, tol=SVC_TOL).fit(X, y)
    np.testing.assert_allclose(wide.coef_, ref.coef_, rtol=RTOL, atol=RTOL * np.abs(ref.coef_).max())
    np.testing.assert_allclose(wide.intercept_, ref.intercept_, rtol=RTOL, atol=RTOL * np.abs(ref.coef_).max())
    primal = LinearSVMQP(formulation="primal").fit(X, y)
    np.testing.assert_allclose(primal.coef_, wide.coef_, rtol=RTOL, atol=RTOL * np.abs(ref.coef_).max())


def test_clone_pipeline_and_grid_search():
    rng = np.random.default_rng(5)
    X, y = _blobs(rng, 40, np.array([[0.0, 0.0, 0.0], [1.5, 1.5, 0.0], [0.0, 1.5, 1.5]]))
    model = LinearSVMQP(C=3.0, solver="osqp", tol=1e-6)
    twin = clone(model)
    assert twin is not model and twin.get_params() == model.get_params()
    assert not hasattr(twin, "coef_")
    pipe = make_pipeline(StandardScaler(), LinearSVMQP()).fit(X, y)
    assert pipe.score(X, y) > 0.8
    search = GridSearchCV(LinearSVMQP(), {"C": [0.01, 1.0]}, cv=3).fit(X, y)
    assert search.best_params_["C"] in (0.01, 1.0)
    assert search.best_estimator_.coef_.shape == (3, 3)


def test_one_class_is_bad_input_with_its_message():
    X = np.arange(12.0).reshape(6, 2)
    with pytest.raises(BadInputError) as err:
        LinearSVMQP().fit(X, ["magnets"] * 6)
    assert str(err.value) == "y: LinearSVMQP needs at least two classes to separate, got one class ('magnets')"


def test_an_unsolved_qp_is_a_computation_error_not_a_model():
    rng = np.random.default_rng(6)
    X, y = _blobs(rng, 50, np.array([[0.0, 0.0], [1.0, 1.0]]))
    model = LinearSVMQP(solver="osqp", formulation="primal", max_iter=5)
    with pytest.raises(ComputationError) as err:
        model.fit(X, y)
    assert str(err.value) == ("LinearSVMQP: the primal QP was not solved to optimality by osqp (status "
                              "'user_limit'); raise max_iter or loosen tol")
    assert not hasattr(model, "coef_")


@pytest.mark.parametrize(("params", "message"), [
    ({"C": 0.0}, "C: must be a positive finite number, got 0.0"),
    ({"solver": "ecos"}, "solver: must be one of clarabel, osqp, got 'ecos'"),
    ({"formulation": "kernel"}, "formulation: must be one of auto, primal, dual, got 'kernel'"),
    ({"multi_class": "ovo"}, "multi_class: must be 'ovr' (one-vs-rest), got 'ovo'"),
    ({"max_iter": 0}, "max_iter: must be a positive integer or None, got 0"),
])
def test_bad_hyper_parameters_are_named_at_fit(params, message):
    model = LinearSVMQP(**params)  # stored unchanged, checked in fit
    assert model.get_params()[next(iter(params))] == next(iter(params.values()))
    with pytest.raises(BadInputError) as err:
        model.fit(np.eye(4), [0, 1, 0, 1])
    assert str(err.value) == message


# Every check of sklearn.utils.estimator_checks passes except `check_array_api_input`, which sklearn skips unless
# SCIPY_ARRAY_API is set (the estimator works on NumPy/SciPy arrays only: cvxpy takes no other array API).
@parametrize_with_checks([LinearSVMQP()])
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)
