"""Wall and CPU time of the main job, `workbench demo` (target 10 min on 2 cores, warm cache); `bench_demo_quick`
times `--quick` (target 2 min), the run the test suite makes."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _time_demo(*flags: str) -> tuple[float, float, int, dict]:
    """(wall s, CPU s of the demo and its worker processes, exit code, the --json payload)."""
    with tempfile.TemporaryDirectory() as tmp:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "workbench", "-q", "demo", "--out", str(Path(tmp) / "demo"), "--json", *flags],
            capture_output=True, text=True,
        )
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        try:
            payload = json.loads(done.stdout) if done.returncode == 0 else {}
        except json.JSONDecodeError:
            payload = {}
        return wall, cpu, done.returncode, payload


def section(title: str, flags: tuple[str, ...], target: float) -> str:
    """A Markdown section with the wall and CPU time of one demo run against its target, and its stages."""
    load_before = os.getloadavg()[0]
    seconds, cpu, rc, payload = _time_demo(*flags)
    name = " ".join(("workbench demo", *flags))
    verdict = "met" if rc == 0 and seconds <= target else (f"FAILED (exit {rc})" if rc else "missed")
    load = os.getloadavg()[0]
    lines = [
        f"## {title}",
        "",
        "One run on both cores, compiled-code cache warm (the first run on a fresh machine compiles the model's C "
        "code once). CPU: the demo process and its sweep workers (user + system).",
        "",
        "| command | wall (s) | CPU (s) | target wall (s) | |",
        "|---|---:|---:|---:|---|",
        f"| `{name}` | {seconds:.1f} | {cpu:.1f} | {target:.0f} | {verdict} |",
        "",
    ]
    from workbench.demo import STAGES

    stages, stages_cpu = payload.get("stages") or {}, payload.get("stages_cpu") or {}
    if stages:
        lines += ["| stage | wall (s) | CPU of the demo process (s) |", "|---|---:|---:|"]
        lines += [f"| {k} | {stages[k]:.1f} | {stages_cpu.get(k, 0.0):.1f} |" for k in STAGES if k in stages]
        lines.append("")
    lines.append(f"Load average (1 min): {load_before:.2f} before, {load:.2f} at the end, on {os.cpu_count()} "
                 "cores (other work on a shared machine inflates the wall time, less the CPU time).")
    return "\n".join(lines)


def run() -> str:
    return section("Main job (`bench_demo`)", (), 600.0)
