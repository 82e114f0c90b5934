"""Wall time of the main job, `workbench demo` (target 5 min); `bench_demo_quick` times `--quick`."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _time_demo(*flags: str) -> tuple[float, int]:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "workbench", "-q", "demo", "--out", str(Path(tmp) / "demo"), *flags],
            capture_output=True, text=True,
        )
        return time.perf_counter() - start, done.returncode


def section(title: str, flags: tuple[str, ...], target: float) -> str:
    """A Markdown section with the wall time of one demo run against its target."""
    seconds, rc = _time_demo(*flags)
    name = " ".join(("workbench demo", *flags))
    verdict = "met" if rc == 0 and seconds <= target else (f"FAILED (exit {rc})" if rc else "missed")
    load = os.getloadavg()[0]
    return "\n".join([
        f"## {title}",
        "",
        "Wall time of one run, on both cores, compiled-code cache warm (the first run on a fresh machine "
        "compiles the model's C code once).",
        "",
        "| command | wall (s) | target (s) | |",
        "|---|---:|---:|---|",
        f"| `{name}` | {seconds:.1f} | {target:.0f} | {verdict} |",
        "",
        f"Load average (1 min) at the end: {load:.2f} on {os.cpu_count()} cores.",
    ])


def run() -> str:
    return section("Main job (`bench_demo`)", (), 300.0)
