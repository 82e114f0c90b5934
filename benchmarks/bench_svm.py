"""Benchmark: `phm.classification.LinearSVMQP` (Clarabel, OSQP; primal and dual) against libsvm and liblinear.

A two-class problem of the diagnosis' shape: 10 features (about the Table-1 feature count), two Gaussian classes
of unit variance whose means differ by 0.3 ... 1.2 per feature (overlapping: a few per cent of the samples are
margin violators, the regime where libsvm's SMO slows down), C = 1, drawn from a seeded numpy Generator, at
1,000, 10,000 and 50,000 samples. Each fit runs in a fresh process on one BLAS thread, after a warm-up fit that
pays for the imports. The time compared is the CPU time of the fit (`time.process_time`, cvxpy's
canonicalisation included for the QPs; every method here is single-threaded): the machine is shared, and wall
time there measures the neighbours. The wall time is reported beside it. The cap is a CPU-time limit
(`RLIMIT_CPU`) on the child process.

- `LinearSVMQP`: Clarabel on the primal and on the dual at tol 1e-9; OSQP on the primal at tol 1e-6 (polished).
- `SVC(kernel="linear")` at its default tol 1e-3 (what a user runs), and at tol 1e-5 up to 10,000 samples (the
  tests compare at 1e-10 on small sets).
- `LinearSVC(loss="hinge")` (liblinear's dual coordinate descent, tol 1e-4): note that it regularises the
  intercept (as an extra feature of value `intercept_scaling`, 10 here), so its optimum is not exactly the QP's.

Agreement is against the Clarabel primal solution: the largest coefficient difference relative to the largest
coefficient, the intercept difference, and the fraction of training samples predicted differently.
Caps: `SVC_CAP_S` for SVC, `OTHER_CAP_S` for the others; a capped fit is reported as such.
`EHSA_BENCH_SVM_SIZES` (comma-separated) overrides the sizes for a trial run.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time

import numpy as np

SIZES = (1_000, 10_000, 50_000)
N_FEATURES = 10
SEED = 20261217
C = 1.0
SVC_CAP_S = 300.0
OTHER_CAP_S = 150.0
METHODS = ("qp-clarabel-primal", "qp-clarabel-dual", "qp-osqp-primal", "SVC", "SVC-tol1e-5", "LinearSVC")
TIGHT_SVC_MAX_N = 10_000  # SVC at tol 1e-5 only up to this size (it is the slowest cell)


def data(n: int, seed: int = SEED) -> tuple[np.ndarray, np.ndarray]:
    """Two overlapping Gaussian classes, `n` samples of `N_FEATURES` features (labels 0/1)."""
    rng = np.random.default_rng([seed, n])
    y = rng.integers(0, 2, n)
    X = rng.standard_normal((n, N_FEATURES)) + np.outer(y, np.linspace(0.3, 1.2, N_FEATURES))
    return X, y


def _model(method: str):
    from sklearn.svm import SVC, LinearSVC

    from phm.classification import LinearSVMQP

    if method == "qp-clarabel-primal":
        return LinearSVMQP(C=C, solver="clarabel", formulation="primal", tol=1e-9)
    if method == "qp-clarabel-dual":
        return LinearSVMQP(C=C, solver="clarabel", formulation="dual", tol=1e-9)
    if method == "qp-osqp-primal":
        return LinearSVMQP(C=C, solver="osqp", formulation="primal", tol=1e-6)
    if method == "SVC":
        return SVC(kernel="linear", C=C)
    if method == "SVC-tol1e-5":
        return SVC(kernel="linear", C=C, tol=1e-5)
    return LinearSVC(loss="hinge", C=C, tol=1e-4, max_iter=200_000, intercept_scaling=10.0)


def _fit_child(method: str, n: int, cap_s: float, queue) -> None:
    import resource
    import warnings

    from threadpoolctl import threadpool_limits

    with threadpool_limits(1), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        Xw, yw = data(200, seed=SEED + 1)
        _model(method).fit(Xw, yw)  # warm-up: imports, first-call costs
        X, y = data(n)
        used = time.process_time()
        resource.setrlimit(resource.RLIMIT_CPU, (int(used + cap_s) + 1, resource.RLIM_INFINITY))  # SIGXCPU
        start, cpu = time.perf_counter(), time.process_time()
        model = _model(method).fit(X, y)
        elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    extra = {}
    if hasattr(model, "n_iter_"):
        extra["iterations"] = int(np.max(np.atleast_1d(model.n_iter_)))
    if hasattr(model, "solver_status_"):
        extra["status"] = model.solver_status_[0]
    queue.put({"time_s": cpu, "wall_s": elapsed, "coef": model.coef_.ravel().copy(),
               "intercept": float(model.intercept_[0]), "pred": model.predict(X), **extra})


def measure(method: str, n: int, cap_s: float) -> dict | None:
    """Fit `method` on `n` samples in a child process; None if it used more than `cap_s` of CPU time."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_fit_child, args=(method, n, cap_s, queue))
    proc.start()
    result = None
    deadline = time.monotonic() + 20 * cap_s + 600.0  # wall-clock backstop on a crowded machine
    while result is None and time.monotonic() < deadline:
        try:
            result = queue.get(timeout=5.0)
        except Exception:  # queue.Empty: still running, unless the CPU limit killed it
            if not proc.is_alive():
                break
    if proc.is_alive():
        proc.terminate()
    proc.join()
    if result is not None and result["time_s"] > cap_s:
        return None
    return result


def run() -> str:
    sizes = tuple(int(s) for s in os.environ.get("EHSA_BENCH_SVM_SIZES", "").split(",") if s) or SIZES
    rows, ratios = [], []
    for n in sizes:
        methods = [m for m in METHODS if m != "SVC-tol1e-5" or n <= TIGHT_SVC_MAX_N]
        results = {m: measure(m, n, SVC_CAP_S if m.startswith("SVC") else OTHER_CAP_S) for m in methods}
        ref = results["qp-clarabel-primal"]
        for m in methods:
            r = results[m]
            if r is None:
                cap = SVC_CAP_S if m.startswith("SVC") else OTHER_CAP_S
                rows.append(f"| {n:,} | {m} | > {cap:.0f} (capped) | — | — | — | — | — |")
                continue
            if ref is not None:
                dw = np.max(np.abs(r["coef"] - ref["coef"])) / np.max(np.abs(ref["coef"]))
                db = abs(r["intercept"] - ref["intercept"])
                dp = float(np.mean(r["pred"] != ref["pred"]))
                agree = f"{dw:.1e} | {db:.1e} | {100 * dp:.2f} %"
            else:
                agree = "— | — | —"
            info = ", ".join(([r["status"]] if "status" in r else [])
                             + ([f"{r['iterations']} it"] if "iterations" in r else []))
            rows.append(f"| {n:,} | {m} | {r['time_s']:.2f} | {r['wall_s']:.2f} | {agree} | {info} |")
        svc = results["SVC"]
        for m in ("qp-clarabel-primal", "qp-clarabel-dual", "qp-osqp-primal"):
            qp = results[m]
            if qp is None:
                ratio = "QP capped"
            elif svc is None:
                ratio = f"> {SVC_CAP_S / qp['time_s']:.1f}x (SVC capped)"
            else:
                ratio = f"{svc['time_s'] / qp['time_s']:.2f}x"
            lin = results["LinearSVC"]
            lin_ratio = "—" if qp is None or lin is None else f"{lin['time_s'] / qp['time_s']:.2f}x"
            ratios.append(f"| {n:,} | {m} | {ratio} | {lin_ratio} |")
    return "\n".join([
        "## svm: LinearSVMQP (cvxpy QP) against SVC(kernel='linear') and LinearSVC",
        "",
        f"Two overlapping Gaussian classes, {N_FEATURES} features, C = {C:g}, seed {SEED}; one fit per cell in a "
        "fresh process on one BLAS thread after a warm-up fit; CPU time of `fit` (cvxpy's canonicalisation "
        "included; all single-threaded; the machine is shared, so wall time is given only beside it). "
        "Agreement against the Clarabel primal optimum: largest coefficient difference / largest "
        "coefficient, intercept difference, training samples predicted differently. SVC at its default "
        "tol 1e-3 (and at 1e-5 up to 10k samples); LinearSVC (hinge, tol 1e-4) regularises its intercept, so it "
        f"solves a slightly different problem. CPU-time caps: SVC {SVC_CAP_S:.0f} s, others {OTHER_CAP_S:.0f} s.",
        "",
        "| samples | method | fit CPU (s) | fit wall (s) | rel. coef diff | intercept diff "
        "| predictions differing | status |",
        "|---:|---|---:|---:|---:|---:|---:|---|",
        *rows,
        "",
        "Speed-up of each QP (CPU time): SVC / QP and LinearSVC / QP (target in issue 17: the QP at "
        "least 2x faster than SVC from 10k samples up).",
        "",
        "| samples | QP | SVC / QP | LinearSVC / QP |",
        "|---:|---|---:|---:|",
        *ratios,
    ]) + "\n"


if __name__ == "__main__":
    print(run())
