"""Fault classification: the soft-margin linear support vector machine written as a quadratic programme.

Section 5.1 of the seed names the fault mode with a linear SVM fed with the feature vector multiplied element-wise
by the alarm vector. `LinearSVMQP` states the SVM as a QP in cvxpy and hands it to Clarabel (an interior-point
solver, the default) or OSQP (ADMM), one binary problem per class (one-vs-rest) when there are more than two.

Primal (hinge loss, per-sample weights s_i, labels y_i in {-1, +1})::

    minimise   1/2 ||w||^2 + C sum_i s_i xi_i
    subject to y_i (w . x_i + b) >= 1 - xi_i,   xi_i >= 0

Dual (the same optimum; w = sum_i alpha_i y_i x_i, b the multiplier of the equality)::

    minimise   1/2 ||sum_i alpha_i y_i x_i||^2 - sum_i alpha_i
    subject to 0 <= alpha_i <= C s_i,   sum_i y_i alpha_i = 0

`formulation="auto"` takes the dual at every size, a measured choice (`benchmarks/bench_svm.py`, two classes,
10 features, Clarabel at tol 1e-9, CPU time of the fit with cvxpy's canonicalisation): 1,000 samples, primal
0.06 s / dual 0.05 s; 10,000, 0.62 / 0.44 s; 50,000, 3.75 / 2.65 s; the two optima agree to 1e-8. Why they are
close: with a linear kernel both QPs hold the data as the same n x d block (cvxpy writes the dual's quadratic as
||X^T (y * alpha)||^2 with d auxiliary variables, never the dense n x n Gram matrix), so the interior-point KKT
systems have about the same non-zeros; the dual has one variable per sample (n + d against n + d + 1) and box
bounds in place of the primal's n margin rows, and Clarabel takes fewer iterations on it (14 against 19 at
50,000). Its intercept is the multiplier of the equality constraint, as accurate as the primal's variable.
The primal stays available (``formulation="primal"``) as the cross-check the tests use.

Solver: Clarabel is the default, measured: it reaches the optimum in 12-19 iterations at every size, where OSQP
(ADMM, polished) needs 48,000 iterations and 47 s at 10,000 samples and passes its 150 s cap at 50,000. Against
libsvm (`SVC(kernel="linear")`, default tol) the Clarabel QP is 0.5x as fast at 1,000 samples, 3.6-5.1x faster
at 10,000 and 24-34x faster at 50,000 (benchmarks/RESULTS.md, section svm).
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import _check_sample_weight, check_is_fitted, validate_data

from bench_data.errors import BadInputError, ComputationError

SOLVERS = ("clarabel", "osqp")
FORMULATIONS = ("auto", "primal", "dual")


class LinearSVMQP(ClassifierMixin, BaseEstimator):
    """Soft-margin linear SVM (hinge loss) solved as a QP by cvxpy with Clarabel or OSQP.

    Parameters
    ----------
    C : float, default 1.0
        Weight of the hinge loss (the inverse of the regularisation), as in `sklearn.svm.SVC`.
    solver : {"clarabel", "osqp"}, default "clarabel"
        QP solver. Clarabel (interior point) reaches 1e-8 optimality in a few tens of iterations; OSQP (ADMM)
        needs many thousands on this QP and is kept as a cross-check (`benchmarks/bench_svm.py`).
    formulation : {"auto", "primal", "dual"}, default "auto"
        Which QP is handed to the solver; "auto" is the dual, measured the faster at every size (see the module
        docstring).
    multi_class : {"ovr"}, default "ovr"
        One-vs-rest: with k > 2 classes, k binary SVMs, each class against the others; the predicted class is
        the one of the largest decision value. With two classes one SVM, positive for ``classes_[1]``.
    tol : float, default 1e-9
        Solver tolerance: Clarabel's gap and feasibility tolerances, OSQP's absolute and relative ones.
    max_iter : int or None, default None
        Iteration limit of the solver (None: the solver's default, 200 for Clarabel, 10,000 for OSQP raised to
        100,000 here).
    solver_options : dict or None, default None
        Further keyword options passed to the solver through `cvxpy.Problem.solve`.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    coef_ : ndarray of shape (1, n_features) for two classes, (n_classes, n_features) otherwise
    intercept_ : ndarray of shape (1,) or (n_classes,)
    n_features_in_ : int
    formulation_ : str
        The QP solved ("primal" or "dual").
    solver_status_ : list of str
        cvxpy's status of each binary problem (all "optimal" after a successful fit).
    n_iter_ : list of int
        Solver iterations of each binary problem.
    solve_time_ : float
        Wall time of the whole fit, s (canonicalisation by cvxpy included).
    """

    def __init__(
        self,
        C: float = 1.0,
        solver: str = "clarabel",
        formulation: str = "auto",
        multi_class: str = "ovr",
        tol: float = 1e-9,
        max_iter: int | None = None,
        solver_options: dict[str, Any] | None = None,
    ):
        self.C = C
        self.solver = solver
        self.formulation = formulation
        self.multi_class = multi_class
        self.tol = tol
        self.max_iter = max_iter
        self.solver_options = solver_options

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.sparse = True
        return tags

    def _check_params(self) -> None:
        if not (isinstance(self.C, (int, float, np.floating, np.integer)) and np.isfinite(self.C) and self.C > 0):
            raise BadInputError("C", f"must be a positive finite number, got {self.C!r}")
        if self.solver not in SOLVERS:
            raise BadInputError("solver", f"must be one of {', '.join(SOLVERS)}, got {self.solver!r}")
        if self.formulation not in FORMULATIONS:
            raise BadInputError("formulation",
                                f"must be one of {', '.join(FORMULATIONS)}, got {self.formulation!r}")
        if self.multi_class != "ovr":
            raise BadInputError("multi_class", f"must be 'ovr' (one-vs-rest), got {self.multi_class!r}")
        if not (isinstance(self.tol, (int, float, np.floating)) and 0 < self.tol < 1):
            raise BadInputError("tol", f"must be a number in (0, 1), got {self.tol!r}")
        if self.max_iter is not None and not (isinstance(self.max_iter, (int, np.integer)) and self.max_iter >= 1):
            raise BadInputError("max_iter", f"must be a positive integer or None, got {self.max_iter!r}")

    def fit(self, X, y, sample_weight=None) -> LinearSVMQP:
        """Solve the QP(s) on features `X` (n_samples, n_features) and labels `y`; returns `self`.

        Raises `BadInputError` for fewer than two classes and `ComputationError` when a QP is not solved to
        optimality (any cvxpy status but "optimal", or a solver failure).
        """
        self._check_params()
        X, y = validate_data(self, X, y, accept_sparse=("csr", "csc"), dtype=np.float64)
        check_classification_targets(y)
        sample_weight = _check_sample_weight(sample_weight, X, dtype=np.float64)
        self.classes_, y_index = np.unique(y, return_inverse=True)
        if len(self.classes_) < 2:
            only = np.asarray(self.classes_[0]).item()
            raise BadInputError("y",
                                f"LinearSVMQP needs at least two classes to separate, got one class ({only!r})")
        self.formulation_ = self.formulation if self.formulation != "auto" else "dual"
        targets = [1] if len(self.classes_) == 2 else range(len(self.classes_))
        start = time.perf_counter()
        coefs, intercepts, self.solver_status_, self.n_iter_ = [], [], [], []
        for k in targets:
            signs = np.where(y_index == k, 1.0, -1.0)
            w, b, status, iters = self._solve_binary(X, signs, sample_weight)
            coefs.append(w)
            intercepts.append(b)
            self.solver_status_.append(status)
            self.n_iter_.append(iters)
        self.solve_time_ = time.perf_counter() - start
        self.coef_ = np.vstack(coefs)
        self.intercept_ = np.asarray(intercepts, dtype=float)
        return self

    def _solver_kwargs(self) -> dict[str, Any]:
        import cvxpy as cp

        if self.solver == "clarabel":
            kwargs: dict[str, Any] = {"solver": cp.CLARABEL, "tol_gap_abs": self.tol, "tol_gap_rel": self.tol,
                                      "tol_feas": self.tol}
            if self.max_iter is not None:
                kwargs["max_iter"] = int(self.max_iter)
        else:
            kwargs = {"solver": cp.OSQP, "eps_abs": self.tol, "eps_rel": self.tol, "polishing": True,
                      "max_iter": int(self.max_iter) if self.max_iter is not None else 100_000}
        kwargs.update(self.solver_options or {})
        return kwargs

    def _solve_binary(self, X, signs: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, float, str, int]:
        """One binary SVM: weights w, intercept b, cvxpy status and the solver's iteration count."""
        import cvxpy as cp
        import scipy.sparse as sp

        n, d = X.shape
        A = sp.csr_matrix(X).multiply(signs[:, None]).tocsr() if sp.issparse(X) else X * signs[:, None]
        bound = self.C * weight
        if self.formulation_ == "primal":
            w, b, xi = cp.Variable(d), cp.Variable(), cp.Variable(n, nonneg=True)
            problem = cp.Problem(
                cp.Minimize(0.5 * cp.sum_squares(w) + bound @ xi),
                [A @ w + signs * b + xi >= 1],
            )
        else:
            alpha = cp.Variable(n)
            balance = signs @ alpha == 0
            problem = cp.Problem(
                cp.Minimize(0.5 * cp.sum_squares(A.T @ alpha) - cp.sum(alpha)),
                [alpha >= 0, alpha <= bound, balance],
            )
        try:
            with warnings.catch_warnings():  # an inaccurate solution is an error below, not a warning
                warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
                problem.solve(**self._solver_kwargs())
        except cp.error.SolverError as err:
            raise ComputationError(f"LinearSVMQP: the {self.solver} solver failed on the {self.formulation_} QP "
                                   f"({err})") from None
        if problem.status != cp.OPTIMAL:
            raise ComputationError(
                f"LinearSVMQP: the {self.formulation_} QP was not solved to optimality by {self.solver} "
                f"(status {problem.status!r}); raise max_iter or loosen tol"
            )
        stats = problem.solver_stats
        iters = int(stats.num_iters) if stats is not None and stats.num_iters is not None else -1
        if self.formulation_ == "primal":
            return np.asarray(w.value, dtype=float).ravel(), float(b.value), problem.status, iters
        coef = np.asarray(A.T @ alpha.value, dtype=float).ravel()
        # Stationarity of the dual in a free support vector (0 < alpha_i < C s_i) reads y_i (w . x_i + nu) = 1
        # with nu the multiplier of sum_i y_i alpha_i = 0 (cvxpy's sign convention): b = nu.
        return coef, float(balance.dual_value), problem.status, iters

    def decision_function(self, X) -> np.ndarray:
        """Signed distances to the hyperplane(s) times ||w||: shape (n,) for two classes, (n, n_classes)."""
        check_is_fitted(self)
        X = validate_data(self, X, accept_sparse=("csr", "csc"), dtype=np.float64, reset=False)
        scores = np.asarray(X @ self.coef_.T) + self.intercept_
        return scores.ravel() if scores.shape[1] == 1 else scores

    def predict(self, X) -> np.ndarray:
        """The class of the largest decision value (two classes: ``classes_[1]`` where it is positive)."""
        scores = self.decision_function(X)
        index = (scores > 0).astype(int) if scores.ndim == 1 else np.argmax(scores, axis=1)
        return self.classes_[index]
