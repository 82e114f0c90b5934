"""Benchmark: what the bench runs determine on the real EHSA model (issue 14), scored against the truth files.

Two units: the shipped reference campaign (bench_data/reference) and a second unit drawn with seed 7 on the
same bench grid (12 healthy runs: 85-100 % supply x 0/30/60 % load). Per parameter of the default set: the
estimate's error in posterior std and in production tolerances, whether the 95 % interval holds the truth, the
posterior/prior std ratio and the class; the seal gap's error in um; the held-out fit; CPU and wall seconds.

Two sizes (`FIT_DETERMINATION=full|reduced`, default full):
- full: the `Calibrator` defaults (all stages, every healthy run but the held-out one, one thread);
- reduced: the suite's reduction (tests/test_identification_reference.py: six runs fitted, closed loop only,
  one 2.5 s window per run, two threads).

`python -m benchmarks.run fit_determination` updates RESULTS.md.
"""

from __future__ import annotations

import json
import os
import resource
import tempfile
import time
from pathlib import Path

REFERENCE = Path(__file__).resolve().parent.parent / "bench_data" / "reference"
SECOND_UNIT_SEED = 7
FIT = ((0.85, 0.0), (0.85, 0.6), (0.90, 0.3), (0.95, 0.6), (1.00, 0.0), (1.00, 0.3))  # the reduced size's runs
HELD = (0.95, 0.3)


def _healthy(folder: Path) -> dict:
    from identification.data import read_runs

    out = {}
    for run in read_runs([str(p) for p in sorted(folder.glob("run_*.parquet"))]):
        md = run.metadata
        if not float(md.get("leakage_setting") or 0.0):
            out[(round(float(md["supply_fraction"]), 2), round(float(md["load_fraction"]), 2))] = run
    return out


def _fit(folder: Path, size: str):
    from identification.calibrator import Calibrator, WindowSpec

    by = _healthy(folder)
    held = by[HELD]
    if size == "reduced":
        runs = [by[k] for k in FIT] + [held]
        cal = Calibrator(holdout=[held.name], stages=(), window=WindowSpec(lengths_s=(2.5,), rate_hz=100.0),
                         threads=2)
    else:
        runs = list(by.values())
        cal = Calibrator(holdout=[held.name])
    t0, c0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF).ru_utime
    cal.fit(runs)
    return cal, time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF).ru_utime - c0


def _second_unit(tmp: Path) -> Path:
    from workbench.virtual_bench.campaign import generate_campaign
    from workbench.virtual_bench.make_reference import CONFIG, SETTINGS
    from workbench.virtual_bench.units import draw_unit

    folder = tmp / "campaign"
    generate_campaign(draw_unit(SECOND_UNIT_SEED), folder, pressures=(0.85, 0.90, 0.95, 1.00),
                      loads=(0.0, 0.3, 0.6), leakages=(), duration=SETTINGS["duration"], seed=1, workers=1,
                      config=CONFIG)
    return folder


def _unit_lines(label: str, cal, truth: dict, wall: float, cpu: float) -> list[str]:
    lines = [f"### {label}", "",
             "| parameter | estimate error (posterior std) | error (tolerances) | in 95 % interval | "
             "posterior/prior std | class | calibrated.toml |", "|---|---:|---:|---|---:|---|---|"]
    for p in cal.parameters_:
        t = truth[p.name]
        used = "estimate" if p.used_value == p.estimate else "nominal"
        lines.append(f"| {p.name} | {(p.estimate - t) / p.std:+.2f} | {(p.estimate - t) / p.prior_std:+.2f} | "
                     f"{'yes' if p.ci95_low <= t <= p.ci95_high else 'NO'} | {p.std_ratio:.2f} | "
                     f"{p.determination} | {used} |")
    gap = next((p for p in cal.parameters_ if p.name == "h_leak"), None)
    fits = {f.channel: f.fit_percent for f in cal.validation_}
    det = sum(p.determination == "determined" for p in cal.parameters_)
    lines += ["", f"{det} of {len(cal.parameters_)} determined; "
              + (f"seal gap h_leak error {(gap.estimate - truth['h_leak']) * 1e6:+.3f} um (95 % half-width "
                 f"{(gap.ci95_high - gap.estimate) * 1e6:.3f} um); " if gap else "")
              + "held-out fit " + ", ".join(f"{c} {v:.1f} %" for c, v in fits.items())
              + f"; {len(cal.result_.fit_runs)} runs fitted; noise-model bandwidth up to {cal.result_.hac_lag} "
              f"samples; fit {wall:.0f} s wall, {cpu:.0f} s CPU.", ""]
    return lines


def run() -> str:
    size = os.environ.get("FIT_DETERMINATION", "full")
    what = ("Calibrator defaults, one thread" if size == "full" else
            "the suite reduction: six runs, closed loop, one 2.5 s window each, two threads")
    lines = ["## What the bench runs determine on the EHSA model (issue 14)", "",
             f"Size: {size} ({what}); held out: the 95 % supply / 30 % load run.", ""]
    cal, wall, cpu = _fit(REFERENCE, size)
    truth = json.loads((REFERENCE / "truth.json").read_text())
    lines += _unit_lines("Reference campaign", cal, truth.get("parameters", truth), wall, cpu)
    with tempfile.TemporaryDirectory() as tmp:
        folder = _second_unit(Path(tmp))
        cal, wall, cpu = _fit(folder, size)
        truth = json.loads((folder / "truth.json").read_text())
    lines += _unit_lines(f"Second unit (seed {SECOND_UNIT_SEED})", cal, truth.get("parameters", truth), wall, cpu)
    lines.append(f"Load average {os.getloadavg()[0]:.1f} at the end.")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(run())
