"""Benchmark: wall time to generate the whole reference campaign on 2 worker processes (target < 3 minutes).

Regenerates `bench_data/reference/` into a temporary folder with `make_reference` (the shipped command), times
it, and states the folder's size and whether every file came out byte-identical to the shipped one (it should,
on the same software versions: `campaign.json` lists them).

`run()` returns a Markdown section (collected by `benchmarks/run.py`); `python -m benchmarks.bench_campaign`
prints it.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

TARGET_S = 180.0
WORKERS = 2


def _identical(made: Path, shipped: Path) -> tuple[int, list[str]]:
    """(files compared, names that differ from the shipped reference or are missing there)."""
    names = sorted(p.name for p in made.iterdir() if p.is_file())
    differ = [n for n in names
              if not (shipped / n).is_file() or (shipped / n).read_bytes() != (made / n).read_bytes()]
    return len(names), differ


def run() -> str:
    from workbench.virtual_bench.make_reference import REFERENCE_DIR, SETTINGS, make_reference

    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "reference"
        start = time.perf_counter()
        campaign = make_reference(out, workers=WORKERS)
        wall = time.perf_counter() - start
        size = sum(p.stat().st_size for p in out.iterdir() if p.is_file())
        compared, differ = _identical(out, REFERENCE_DIR)
    simulated = sum(r.duration for r in campaign.runs)
    verdict = "met" if wall < TARGET_S else "NOT met"
    same = "all identical" if not differ else f"{len(differ)} differ ({', '.join(differ[:4])}...)"
    return "\n".join([
        "## Virtual bench: reference campaign generation",
        "",
        f"{WORKERS} worker processes; load average before the run {load[0]:.2f} on {os.cpu_count()} CPUs "
        "(other work on the machine slows this down).",
        "",
        "| runs | simulated (s) | wall (s) | target (s) | size (MB) | vs shipped files |",
        "|---|---|---|---|---|---|",
        f"| {len(campaign.runs)} | {simulated:g} | {wall:.1f} | < {TARGET_S:g} ({verdict}) | {size / 1e6:.2f} "
        f"| {compared} compared, {same} |",
        "",
        f"Each run is {SETTINGS['duration']:g} s of the section-3.2 procedure, simulated by CVODES (rtol 1e-6) "
        "on the acquisition's oversampled grid; injected-leakage runs add a pilot over the slow-ramp phase to set "
        "the restrictor.",
        "",
    ])


if __name__ == "__main__":
    print(run())
