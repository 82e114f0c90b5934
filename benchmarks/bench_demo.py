"""Wall and CPU time of the main job, `workbench demo` (target 10 min on 2 cores, warm cache), per stage;
`bench_demo_quick` times `--quick` (target 2 min), the run the test suite makes.

The demo runs in a child process exactly as `workbench demo` runs it (`workbench.demo.run_demo` with the command's
defaults: 2 sweep workers), so the stages' CPU can be split into the demo process's own and that of the sweep
workers (the fleet's and the DOE's, which the sweep engine stops at the end of its stage). The compiled-code cache
is made warm first: when it holds nothing yet, one untimed `--quick` run fills it (the full demo uses the same
compiled model). Recorded with the machine, the load average before and after, and the cache's state.

    python -m benchmarks.run demo_quick demo
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The child: the demo as `workbench demo [--quick]` runs it, its stage times as JSON on stdout.
CHILD = """
import json, sys
from workbench.demo import run_demo
result = run_demo(sys.argv[1], quick=sys.argv[2] == "quick", workers=int(sys.argv[3]))
print(json.dumps({"stages": [[s.name, s.seconds, s.cpu_seconds, s.worker_cpu_seconds] for s in result.stages],
                  "headline": result.headline}, default=str))
"""
WORKERS = 2  # `workbench demo --workers` default


def _cpu_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_child(quick: bool, out: Path) -> tuple[float, float, int, dict, str]:
    """(wall s, CPU s of the child and its workers, exit code, the child's JSON, its stderr tail)."""
    before = _cpu_children()
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", CHILD, str(out), "quick" if quick else "full", str(WORKERS)],
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    cpu = _cpu_children() - before
    try:
        payload = json.loads(done.stdout.strip().splitlines()[-1]) if done.returncode == 0 else {}
    except (json.JSONDecodeError, IndexError):
        payload = {}
    return wall, cpu, done.returncode, payload, done.stderr[-2000:]


def cache_state() -> tuple[Path | None, int]:
    """The compiled-code cache folder (`workbench.simulation.compile`) and how many files it holds."""
    from workbench.simulation.compile import _cache_dir

    path = _cache_dir()
    return path, (sum(1 for p in path.rglob("*") if p.is_file()) if path is not None else 0)


def warm_cache() -> str:
    """Fill the compiled-code cache by one untimed quick run when it is empty; a sentence saying what was done."""
    path, files = cache_state()
    if path is None:
        return "compiled-code cache off (WORKBENCH_CODEGEN_CACHE): every run compiles."
    if files:
        return f"compiled-code cache warm ({files} files in {path})."
    with tempfile.TemporaryDirectory() as tmp:
        wall, _, rc, _, _ = run_child(True, Path(tmp) / "demo")
    return (f"compiled-code cache was empty: filled by one untimed `--quick` run ({wall:.0f} s wall, exit {rc}); "
            f"now {cache_state()[1]} files in {path}.")


def machine_line() -> str:
    from benchmarks.run import _cpu_model

    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{_cpu_model()}, {usable} usable cores, Python {platform.python_version()}, {platform.platform()}"


def section(title: str, quick: bool, target: float) -> str:
    """A Markdown section with the wall and CPU time of one demo run against its target, and its stages."""
    cache = warm_cache()
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu, rc, payload, err = run_child(quick, Path(tmp) / "demo")
    load_after = os.getloadavg()
    name = "workbench demo" + (" --quick" if quick else "")
    verdict = "met" if rc == 0 and wall <= target else (f"FAILED (exit {rc})" if rc else "missed")
    lines = [
        f"## {title}",
        "",
        f"One run of `{name}` (`workbench.demo.run_demo`, {WORKERS} sweep workers) in a child process; {cache} "
        "CPU: user + system of the demo process and its sweep workers.",
        "",
        "| command | wall (s) | CPU (s) | target wall (s) | |",
        "|---|---:|---:|---:|---|",
        f"| `{name}` | {wall:.1f} | {cpu:.1f} | {target:.0f} | {verdict} |",
        "",
    ]
    stages = payload.get("stages") or []
    if stages:
        lines += ["| stage | wall (s) | CPU, demo process (s) | CPU, sweep workers (s) |", "|---|---:|---:|---:|"]
        lines += [f"| {n} | {w:.1f} | {c:.1f} | {wc:.1f} |" for n, w, c, wc in stages]
        lines += [f"| all stages | {sum(s[1] for s in stages):.1f} | {sum(s[2] for s in stages):.1f} | "
                  f"{sum(s[3] for s in stages):.1f} |", ""]
    elif rc:
        lines += ["```", err.strip(), "```", ""]
    lines.append("Load average (1, 5, 15 min): " + ", ".join(f"{x:.2f}" for x in load_before) + " before, "
                 + ", ".join(f"{x:.2f}" for x in load_after) + f" after. Machine: {machine_line()}.")
    return "\n".join(lines)


def run() -> str:
    return section("Main job (`bench_demo`)", False, 600.0)
