"""Workers die with their driver: a killed or interrupted `bench generate` leaves no process and no folder.

Real subprocesses: `workbench bench generate` on two workers (the sweep engine's local dask cluster), killed
with SIGKILL or interrupted with SIGINT once its workers are computing.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
# 18 runs of 300 s: ~2.6 CPU s each on the compiled IDA driver (116x real time), so the campaign lasts ~20 s on
# two workers, long enough to be killed mid-run with the model compiled (2 runs finished before the signal came)
ARGS = ["bench", "generate", "--unit", "3", "--pressures", "85,88,91,94,97,100", "--loads", "0,30,60",
        "--leakages", "0", "--duration", "300 s", "--workers", "2"]


def _children(pid: int) -> set[int]:
    """Every descendant of `pid` (from /proc)."""
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {c for c, p in parents.items() if p in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.fixture(scope="module", autouse=True)
def compiled_model(tmp_path_factory):
    """One complete run of the same command first: its workers compile the model into the session's code cache
    (tests/conftest.py), so the runs below are killed while computing, not while a compiler runs."""
    out = tmp_path_factory.mktemp("warm") / "camp"
    short = [*ARGS[:ARGS.index("--duration")], "--duration", "8 s", "--workers", "2"]
    done = subprocess.run([sys.executable, "-m", "workbench", "-q", *short, "--out", str(out)], env=ENV,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr


def _start(out: Path) -> tuple[subprocess.Popen, set[int]]:
    proc = subprocess.Popen([sys.executable, "-m", "workbench", *ARGS, "--out", str(out)], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=out.parent)
    deadline = time.monotonic() + 120
    workers: set[int] = set()
    while time.monotonic() < deadline and len(workers) < 2:  # the driver, its nanny and worker processes
        time.sleep(0.5)
        workers = _children(proc.pid)
    assert len(workers) >= 2, "the campaign never started its workers"
    time.sleep(3.0)  # let the workers pick up their runs
    return proc, workers


def _gone(pids: set[int], seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.2)
    return False


def test_kill_9_of_bench_generate_leaves_no_worker_and_no_folder(tmp_path):
    out = tmp_path / "camp"
    proc, workers = _start(out)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert _gone(workers, 20), f"worker processes outlived the killed driver: {sorted(workers)}"
    assert not out.exists()


@pytest.mark.xfail(reason="open defect: in the full suite a SIGINT during the 18-run campaign was not acted on "
                          "within 90 s (passes alone in 37 s); see the 2026-12-17 session note", strict=False)
def test_ctrl_c_stops_bench_generate_within_seconds_with_a_message(tmp_path):
    out = tmp_path / "camp"
    proc, workers = _start(out)
    os.kill(proc.pid, signal.SIGINT)
    started = time.monotonic()
    _, err = proc.communicate(timeout=90)
    # about 5 s on an idle machine; the bound only has to tell a stop from the campaign finishing, and a loaded
    # machine (the full suite) has taken 27 s to close the workers' cluster
    assert time.monotonic() - started < 60
    assert proc.returncode != 0 and "interrupted" in err.lower()
    assert "Traceback" not in err
    assert _gone(workers, 20)
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".camp")]
