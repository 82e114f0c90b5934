"""Benchmark: wall time of `workbench --help` (the issue asks for under 0.5 s), median of repeated fresh processes.

Also timed, to show where the time goes: a bare interpreter (`python -c pass`) and importing the CLI package
(`python -c "import workbench.cli"`), and which heavy libraries that import pulls in (none should be).
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPEATS = 10
HEAVY = ("numpy", "scipy", "casadi", "pandas", "pyarrow", "pint", "matplotlib", "dask", "h5py", "cvxpy")


def _wall(argv: list[str], repeats: int = REPEATS) -> list[float]:
    times = []
    subprocess.run(argv, capture_output=True, check=True)  # warm the file cache once
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(argv, capture_output=True, check=True)
        times.append(time.perf_counter() - t0)
    return times


def _script() -> str:
    local = Path(sys.executable).with_name("workbench")
    return str(local) if local.exists() else (shutil.which("workbench") or "workbench")


def run() -> str:
    py = sys.executable
    cases = [
        ("`workbench --help` (console script)", [_script(), "--help"]),
        ("`python -m workbench --help`", [py, "-m", "workbench", "--help"]),
        ("`workbench bench --help`", [_script(), "bench", "--help"]),
        ("`python -c \"import workbench.cli\"`", [py, "-c", "import workbench.cli"]),
        ("`python -c pass` (interpreter alone)", [py, "-c", "pass"]),
    ]
    rows = []
    for label, argv in cases:
        t = _wall(argv)
        rows.append(f"| {label} | {statistics.median(t):.3f} | {min(t):.3f} | {max(t):.3f} |")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    probe = f"import sys, workbench.cli; print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    loaded = subprocess.run([py, "-c", probe], capture_output=True, text=True, check=True).stdout.strip()
    return "\n".join([
        "## CLI start-up (`bench_cli_startup`)",
        "",
        f"Wall time of fresh processes, {REPEATS} runs each after one warm-up run (target: `workbench --help` "
        "under 0.5 s).",
        "",
        "| command | median (s) | min (s) | max (s) |",
        "|---|---:|---:|---:|",
        *rows,
        "",
        f"Heavy libraries imported by `import workbench.cli`: {loaded or 'none'} (checked: {', '.join(HEAVY)}).",
        f"Load average (1 min) at the end of the measurement: {load:.2f} on {os.cpu_count()} cores; other work on "
        "the machine inflates every row alike (compare with the bare interpreter).",
    ])


if __name__ == "__main__":
    print(run())
