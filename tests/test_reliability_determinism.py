"""Determinism across machines (issue 15, item 8): what differed is pinned.

Measured here: regenerating the first reference run with OPENBLAS_CORETYPE=Haswell and =Prescott (the BLAS
kernels OpenBLAS picks on different CPUs) gave different bytes; the only difference was the flowmeter's steady
reading, a `numpy.linalg.lstsq` fit. It is now solved in closed form with exactly rounded sums, so the BLAS
kernel no longer matters; this test runs it under both kernels in fresh processes. (The generated C code's
pinned `-ffp-contract=off` is tested in test_reliability_env.py.)
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

_FIT = """
import numpy as np
from workbench.virtual_bench.procedure import steady_flow
rng = np.random.default_rng(1)
t = np.arange(1037) * 2e-3
reading = 4.2e-5 + 1.3e-5 * np.exp(-t / 0.8) + 2e-7 * rng.standard_normal(t.size)
basis = np.column_stack([np.ones_like(t), np.exp(-t / 0.8)])
print(repr(steady_flow(t, reading, (0.0, t[-1]), 0.8)), repr(np.linalg.lstsq(basis, reading, rcond=None)[0][0]))
"""


def _fits(core: str) -> tuple[str, str]:
    """(closed-form steady flow, numpy.linalg.lstsq's) in a fresh process on OpenBLAS kernel `core`."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_CORETYPE": core}
    done = subprocess.run([sys.executable, "-c", _FIT], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    closed, lstsq = done.stdout.split()
    return closed, lstsq


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="OpenBLAS x86 kernels")
def test_the_steady_flowmeter_reading_does_not_depend_on_the_blas_kernel():
    (closed_a, lstsq_a), (closed_b, lstsq_b) = _fits("Haswell"), _fits("Prescott")
    if lstsq_a == lstsq_b:
        pytest.skip("the two BLAS kernels agree on this machine: nothing to tell apart")
    assert closed_a == closed_b  # lstsq measured here: 4.1992526568956875e-05 vs 4.199252656895688e-05


def test_the_closed_form_fit_is_the_least_squares_fit():
    from workbench.virtual_bench.procedure import steady_flow

    rng = np.random.default_rng(1)
    t = np.arange(1037) * 2e-3
    reading = 4.2e-5 + 1.3e-5 * np.exp(-t / 0.8) + 2e-7 * rng.standard_normal(t.size)
    inside = (t >= 0.2) & (t <= 2.9)
    basis = np.column_stack([np.ones(inside.sum()), np.exp(-(t[inside] - t[inside][0]) / 0.8)])
    expected = np.linalg.lstsq(basis, reading[inside], rcond=None)[0][0]
    assert steady_flow(t, reading, (0.2, 2.9), 0.8) == pytest.approx(expected, rel=1e-12)
    exact = 4.2e-5 + 0.0 * t  # no transient: the steady value itself
    assert steady_flow(t, exact, (0.2, 2.9), 0.8) == pytest.approx(4.2e-5, rel=1e-14)
