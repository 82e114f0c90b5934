"""Regenerate the shipped reference campaign in `bench_data/reference/`, bit for bit.

    python -m workbench.virtual_bench.make_reference [--out DIR] [--workers N]

One unit (drawn with `UNIT_SEED`), the seed's bench grid: 4 supply pressures x 3 load levels without injected
leakage, plus 1, 2 and 3 L/min of injected leakage at 30 % load and full supply. Durations and rate are chosen so
the folder stays under 5 MB (`SIZE_LIMIT`). The folder's README.md is written from `readme_text` so the whole
folder is reproduced; the files do not depend on the number of workers.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path
from typing import Any

from bench_data.atomic import copy_atomic, write_text_atomic
from workbench.virtual_bench.acquisition import AcquisitionConfig
from workbench.virtual_bench.campaign import (
    BENCH_TRUTH_FILE,
    MANIFEST_FILE,
    Campaign,
    CampaignConfig,
    generate_campaign,
)
from workbench.virtual_bench.rig import LPM
from workbench.virtual_bench.units import TRUTH_FILE, draw_unit

REFERENCE_DIR = Path(__file__).resolve().parents[2] / "bench_data" / "reference"
UNIT_SEED = 2021  # the seed paper's year
SEED = 0
SETTINGS: dict[str, Any] = {
    "pressures": (0.85, 0.90, 0.95, 1.00),
    "loads": (0.0, 0.3, 0.6),
    "leakages": tuple(q * LPM for q in (1.0, 2.0, 3.0)),
    "leakage_pressures": (1.00,),
    "duration": 18.0,  # s: 6.5 s procedure lead-in, then 11.5 s of the on-ground sequence (sines, steps)
}
CONFIG = CampaignConfig(acquisition=AcquisitionConfig(sample_rate=500.0, oversampling=2))
SIZE_LIMIT = 5_000_000  # bytes in the repository
COMMAND = "python -m workbench.virtual_bench.make_reference"


#: The files of a campaign result folder that the shipped reference keeps (the manifest and summary of a result
#: folder record the time, host and software of the run, so they would differ at every regeneration).
KEPT = (MANIFEST_FILE, TRUTH_FILE, BENCH_TRUTH_FILE)


def make_reference(out: str | Path = REFERENCE_DIR, workers: int = 2, progress=None) -> Campaign:
    """Generate the reference campaign and put its data files and README into `out`, replacing earlier ones."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.name}.make-") as scratch:
        campaign = generate_campaign(draw_unit(UNIT_SEED), Path(scratch) / "campaign", **SETTINGS, seed=SEED,
                                     workers=workers, config=CONFIG, progress=progress)
        for old in out.glob("run_*.parquet"):
            old.unlink()
        for name in [r.file for r in campaign.runs] + list(KEPT):
            copy_atomic(campaign.folder / name, out / name)
    campaign = dataclasses.replace(campaign, folder=out)
    write_text_atomic(out / "README.md", readme_text(campaign))
    return campaign


def readme_text(campaign: Campaign) -> str:
    """The folder's README: what is in it and the one command that regenerates it (deterministic text)."""
    rows = "\n".join(
        f"| `{r.file}` | {r.supply_fraction:.0%} | {r.load_fraction:.0%} | {r.leakage_setting_lpm:g} | "
        f"{r.flowmeter_steady / LPM:.3f} | {r.delta_p_steady / 1e5:.1f} |"
        for r in campaign.runs
    )
    acq = CONFIG.acquisition
    return f"""# Reference campaign of the virtual bench

Bench runs of one virtual unit under test, `{campaign.unit["serial_number"]}` ({campaign.unit["source"]}),
on the virtual test bench of `workbench.virtual_bench` (the seed's modified production bench, section 3.2).

- {len(campaign.runs)} runs of {SETTINGS["duration"]:g} s at {acq.sample_rate:g} Hz, bench seed {campaign.seed};
- anti-alias filter: Butterworth of order {acq.anti_alias_order} at {acq.anti_alias_cutoff * acq.sample_rate:g} Hz;
  16-bit ADCs; sensor noise and ADC step of each channel in the run metadata (`noise_*`, `adc_lsb_*`).

Regenerate it with

    {COMMAND}

Which promise holds where:

- **Same machine, same software** (the versions listed in `campaign.json`, the same C compiler): the same files,
  bit for bit, for any `--workers` (tested by `tests/test_virtual_bench_campaign.py`).
- **Another machine**: the same numbers within a stated tolerance, not the same bytes. Every sample of an
  acquired channel lies within one ADC step (`adc_lsb_*` in the run metadata, with 1 % for the float32
  rounding of the stored value) of the shipped one, and at most 5 % of a channel's samples differ at all;
  unquantised channels agree to 1e-9 of their range (`tests/test_simulation_lanes.py` regenerates the first
  run and checks this; the run metadata's steady readings, means of quantised channels, move by a fraction of
  an ADC step: 7 Pa of delta p here, against a 1221 Pa step). Measured on the machine this
  was written on against the shipped files: 0.01-1.9 % of the samples of the acquired channels differ by one ADC
  step (p1, p2, delta_p the most), the position command by ~1e-20 m.

What differs between machines and what is pinned: OpenBLAS picks its kernels by CPU (`OPENBLAS_CORETYPE=Haswell`
and `=Prescott` gave different runs here, through the `lstsq` of the flowmeter fit, now solved in closed form
with exactly rounded sums, so no BLAS call remains in the data path); the generated C code is compiled with
`-ffp-contract=off` and never with `-march` or `-ffast-math` (`workbench/simulation/compile.py`), so no fused
multiply-add appears where the CPU has one. numpy's SIMD kernels for `sin`/`cos`/`exp` (AVX-512 machines use
other ones) and libm cannot be pinned from inside the workbench: to reproduce the bytes elsewhere, regenerate on
a machine of the same CPU features (numpy's `NPY_DISABLE_CPU_FEATURES` can switch newer ones off).

- `run_*.parquet`: one run each, channels in SI units, the settings and the procedure's phase times in the run
  metadata (`workbench bench inspect bench_data/reference` shows them).
- `campaign.json`: the campaign manifest (unit, seed, settings, acquisition, bench, procedure, and per run its
  file, SHA-256 and settings).
- `truth.json`: the unit's true parameters (name -> SI value, the names of the parameter table), and
  `truth_bench.json`: the bench's hidden truth (sensor calibration errors, restrictor openings, reducer set
  points). Only tests read them, to score a calibration; nothing in `identification` may.

Each run follows the section-3.2 procedure: slow pressurisation with a slow position ramp against the load, a
steady slow ramp in which the restrictor is set so that the flowmeter reads the target leakage, back to the
mechanical zero, then the repeating on-ground sequence of sines, steps and ramps.

| file | supply | load | leakage set (L/min) | flowmeter, slow ramp (L/min) | delta p, slow ramp (bar) |
|---|---|---|---|---|---|
{rows}
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REFERENCE_DIR, help="folder to (re)write")
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    args = parser.parse_args(argv)

    def show(done: int, total: int, test_id: str) -> None:
        print(f"[{done}/{total}] {test_id}", file=sys.stderr, flush=True)

    campaign = make_reference(args.out, args.workers, show)
    size = campaign.size
    print(f"wrote {len(campaign.runs)} runs to {campaign.folder} ({size / 1e6:.2f} MB) in "
          f"{campaign.wall_time:.1f} s")
    if size > SIZE_LIMIT:
        print(f"error: the reference campaign is {size / 1e6:.2f} MB, above {SIZE_LIMIT / 1e6:g} MB",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
