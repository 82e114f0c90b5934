"""Wall and CPU time of `workbench demo --quick` (target 2 min), the run the test suite makes, per stage
(benchmarks/bench_demo.py)."""

from __future__ import annotations

from benchmarks.bench_demo import section


def run() -> str:
    return section("Main job, quick (`bench_demo_quick`)", True, 120.0)
