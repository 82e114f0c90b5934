"""A test campaign on the virtual bench: every run of one unit, written atomically to one folder.

`generate_campaign(unit, out, ...)` plans the runs (every supply pressure x load level without injected leakage,
plus every supply pressure x injected leakage at the leakage load, 30 % of stall as in the seed), runs them in a
process pool and writes, into `out`:

- one Parquet file per run (`bench_data.io.write_run`), with its settings in the `RunMetadata`;
- `campaign.json`, the manifest: unit, seed, settings, acquisition, bench, procedure, and per run its file,
  SHA-256 and settings (what the technician knows);
- `truth.json`: the unit's true parameters (name -> SI value), for tests that score a calibration only;
- `truth_bench.json`: the bench's hidden truth (sensor calibration errors, the flowmeter's gain error, the
  reducer's actual set points, the restrictor openings, the oil temperature profile), for tests only.

The folder is built under a temporary name next to `out` and renamed into place when complete; a failure leaves
nothing behind. Every random draw comes from `numpy.random.SeedSequence(seed)`: the bench's from child (0,), a
run's from a child keyed by its settings (its test id), so a run does not depend on the worker that computes
it, on the other runs or on its place in the plan: the same seed and settings give the same file bytes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench_data.checksums import sha256_file
from bench_data.errors import BadInputError, ComputationError
from workbench.virtual_bench.acquisition import AcquisitionConfig
from workbench.virtual_bench.procedure import (
    ProcedureConfig,
    RunSettings,
    draw_bench_state,
    run_test,
    schedule,
)
from workbench.virtual_bench.rig import LPM, Bench
from workbench.virtual_bench.units import TRUTH_FILE, UnitUnderTest, truth_text

MANIFEST_FILE = "campaign.json"
BENCH_TRUTH_FILE = "truth_bench.json"
FORMAT = "ehsa-virtual-bench-campaign/1"

DEFAULT_PRESSURES = (0.85, 0.90, 0.95, 1.00)  # of nominal supply (seed, section 3.2: 85-100 %)
DEFAULT_LOADS = (0.0, 0.3, 0.6)  # of stall load (seed: no load, 30 %, 60 %)
DEFAULT_LEAKAGES = tuple(q * LPM for q in (0.0, 1.0, 2.0, 3.0))  # m^3/s (seed detected 3.03 L/min on average)
DEFAULT_LEAKAGE_LOAD = 0.3  # of stall: injected-leakage runs need a pressure drop across the chambers
#: Part number written into every run of a virtual unit.
PART_NUMBER = "EHSA-345-VB"

Progress = Callable[[int, int, "RunRecord"], None]


@dataclass(frozen=True)
class CampaignConfig:
    """Everything about the bench and the procedure that is not the run grid."""

    acquisition: AcquisitionConfig = dataclasses.field(default_factory=AcquisitionConfig)
    bench: Bench = dataclasses.field(default_factory=Bench)
    procedure: ProcedureConfig = dataclasses.field(default_factory=ProcedureConfig)
    leakage_load: float = DEFAULT_LEAKAGE_LOAD
    method: str | None = None  # simulation method of `workbench.simulation.simulate` (None: its default)

    def replace(self, **changes: Any) -> CampaignConfig:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class RunRecord:
    """One run in the campaign manifest: its file and settings, and what the flowmeter read."""

    index: int
    file: str
    sha256: str
    test_id: str
    supply_fraction: float
    load_fraction: float
    leakage_setting: float  # m^3/s, the target the restrictor was set to (0: closed)
    leakage_setting_lpm: float
    flowmeter_steady: float  # m^3/s, extrapolated from the slow-ramp phase
    delta_p_steady: float  # Pa, chamber pressure drop in the same window
    duration: float
    samples: int


@dataclass(frozen=True)
class Campaign:
    """What `generate_campaign` wrote."""

    folder: Path
    unit: dict[str, Any]
    seed: int
    runs: tuple[RunRecord, ...]
    wall_time: float  # s, not written to disk (it would break byte-identical regeneration)

    @property
    def files(self) -> list[Path]:
        return [self.folder / r.file for r in self.runs]

    @property
    def size(self) -> int:
        """Bytes on disk of every file in the folder."""
        return sum(p.stat().st_size for p in self.folder.iterdir() if p.is_file())


def run_id(supply: float, load: float, leakage: float) -> str:
    """`s085_l30_q1p00`: supply %, load %, leakage L/min (p for the decimal point)."""
    q = f"{leakage / LPM:.2f}".replace(".", "p")
    return f"s{supply * 100:03.0f}_l{load * 100:02.0f}_q{q}"


def plan_campaign(
    pressures: Sequence[float], loads: Sequence[float], leakages: Sequence[float], duration: float,
    leakage_load: float = DEFAULT_LEAKAGE_LOAD, leakage_pressures: Sequence[float] | None = None,
) -> list[RunSettings]:
    """The runs: pressures x loads without leakage, then leakage pressures x non-zero leakages at `leakage_load`.

    Fractions of nominal supply and stall load; leakages in m^3/s; `leakage_pressures` defaults to `pressures`.
    A zero leakage adds no run of its own (the no-leakage runs are the first block); duplicates are an error.
    """
    leakage_pressures = pressures if leakage_pressures is None else leakage_pressures
    _check_fractions("pressures", pressures, 0.5, 1.1)
    _check_fractions("leakage_pressures", leakage_pressures, 0.5, 1.1)
    _check_fractions("loads", loads, 0.0, 1.0)
    _check_fractions("leakage_load", [leakage_load], 0.0, 1.0)
    if any(not np.isfinite(q) or q < 0 for q in leakages):
        raise BadInputError("leakages", "leakages must be finite and not negative")
    if not (np.isfinite(duration) and duration > 0):
        raise BadInputError("duration", f"must be a positive time, got {duration!r}")
    runs = [RunSettings(run_id(p, f, 0.0), p, f, 0.0, duration) for p in pressures for f in loads]
    if any(q > 0 for q in leakages) and leakage_load <= 0:
        raise BadInputError("leakage_load", "injected-leakage runs need a load (a pressure drop to leak across)")
    runs += [RunSettings(run_id(p, leakage_load, q), p, leakage_load, q, duration)
             for p in leakage_pressures for q in leakages if q > 0]
    ids = [r.test_id for r in runs]
    dupes = sorted({i for i in ids if ids.count(i) > 1})
    if dupes:
        raise BadInputError("campaign", f"the same run is planned twice ({dupes[0]}); remove duplicate settings")
    if not runs:
        raise BadInputError("pressures", "the campaign has no runs")
    return runs


def plan_for(
    config: CampaignConfig, pressures: Sequence[float], loads: Sequence[float], leakages: Sequence[float],
    duration: float, leakage_pressures: Sequence[float] | None = None,
) -> list[RunSettings]:
    """`plan_campaign` with the configuration's leakage load, checking the runs fit the procedure's lead-in."""
    runs = plan_campaign(pressures, loads, leakages, duration, config.leakage_load, leakage_pressures)
    lead_in = schedule(config.bench, config.procedure).sequence_start
    if duration < lead_in:
        raise BadInputError("duration", f"{duration:g} s is shorter than the procedure's lead-in "
                                          f"({lead_in:g} s: pressurisation, slow ramp, back to zero)")
    return runs


def _check_fractions(flag: str, values: Sequence[float], low: float, high: float) -> None:
    if len(values) == 0 and flag != "loads":
        raise BadInputError(flag, "give at least one value")
    for v in values:
        if not (np.isfinite(v) and low <= v <= high):
            raise BadInputError(flag, f"{v * 100:g} % is outside {low * 100:g}-{high * 100:g} %")


def run_seed(seed: int, run_id: str) -> np.random.SeedSequence:
    """The seed sequence of one run, keyed by its test id (stable across plans and processes)."""
    key = int.from_bytes(hashlib.sha256(run_id.encode()).digest()[:8], "little")
    return np.random.SeedSequence(seed, spawn_key=(1, key))


def bench_seed(seed: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(seed, spawn_key=(0,))


# --- the workers --------------------------------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


def _init_worker(params: Any, method: str | None) -> None:
    """Build the unit's simulator once per worker process."""
    from workbench.virtual_bench.simulator import EHSASimulator

    _WORKER["unit"] = EHSASimulator(params, method=method)


def _run_one(job: dict[str, Any]) -> dict[str, Any]:
    """One run, written to the campaign's temporary folder; returns its manifest entry and hidden truth."""
    from bench_data.io import write_run

    settings: RunSettings = job["settings"]
    config: CampaignConfig = job["config"]
    rng = np.random.default_rng(run_seed(job["seed"], settings.test_id))
    result = run_test(_WORKER["unit"], settings, config.bench, config.acquisition, config.procedure,
                      job["state"], rng, job["metadata"])
    path = Path(job["folder"]) / job["file"]
    write_run(result.run, path)
    extra = result.run.metadata.extra
    record = RunRecord(
        index=job["index"], file=job["file"], sha256=sha256_file(path), test_id=settings.test_id,
        supply_fraction=settings.supply_fraction, load_fraction=settings.load_fraction,
        leakage_setting=settings.leakage, leakage_setting_lpm=settings.leakage / LPM,
        flowmeter_steady=float(extra.get("leakage_flowmeter_steady", float("nan"))),
        delta_p_steady=float(extra.get("leakage_delta_p_steady", float("nan"))),
        duration=settings.duration, samples=len(result.run),
    )
    hidden = {"test_id": settings.test_id, **dataclasses.asdict(result.conditions),
              "restrictor_flow_steady": result.restrictor_flow,
              "restrictor_adjustments": list(result.restrictor_log)}
    return {"record": record, "hidden": hidden}


# --- the campaign -------------------------------------------------------------------------------------------


def generate_campaign(
    unit: UnitUnderTest,
    out: str | Path,
    pressures: Sequence[float] = DEFAULT_PRESSURES,
    loads: Sequence[float] = DEFAULT_LOADS,
    leakages: Sequence[float] = DEFAULT_LEAKAGES,
    duration: float = 30.0,
    seed: int = 0,
    workers: int = 2,
    config: CampaignConfig | None = None,
    progress: Progress | None = None,
    overwrite: bool = False,
    leakage_pressures: Sequence[float] | None = None,
) -> Campaign:
    """Generate and write a whole campaign of `unit` into the folder `out` (see the module docstring).

    `pressures` and `loads` are fractions (0.85, 0.3), `leakages` m^3/s, `duration` s per run. `workers` processes
    run in parallel (1: in this process; more are spawned, so a script calling this needs the usual
    `if __name__ == "__main__":` guard). `progress(done, total, record)` is called as each run completes.
    `out` must not exist or be empty unless `overwrite`. Leakage runs use `leakage_pressures` (default all).
    """
    config = config or CampaignConfig()
    runs = plan_for(config, pressures, loads, leakages, duration, leakage_pressures)
    out = Path(out)
    check_output(out, overwrite, workers)
    started = time.perf_counter()
    state = draw_bench_state(config.acquisition, config.bench, np.random.default_rng(bench_seed(seed)))
    width = len(str(len(runs) - 1))
    tmp = out.parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        jobs = [{
            "index": i, "settings": s, "config": config, "state": state, "seed": seed, "folder": str(tmp),
            "file": f"run_{i:0{width}d}_{s.test_id}.parquet",
            "metadata": {"serial_number": unit.serial_number, "part_number": PART_NUMBER,
                         "extra": {"campaign_seed": seed}},
        } for i, s in enumerate(runs)]
        results = _execute(jobs, unit.params, config.method, int(workers), progress)
        records = tuple(r["record"] for r in results)
        _write_json(tmp / MANIFEST_FILE, manifest(unit, seed, runs, config, records))
        (tmp / TRUTH_FILE).write_text(truth_text(unit.params), encoding="utf-8")
        _write_json(tmp / BENCH_TRUTH_FILE, {**state.to_dict(), "runs": [r["hidden"] for r in results]})
        _move_into_place(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return Campaign(out, unit.describe(), seed, records, time.perf_counter() - started)


def _execute(jobs: list[dict[str, Any]], params: Any, method: str | None, workers: int,
             progress: Progress | None) -> list[dict[str, Any]]:
    """Run the jobs (in a process pool when `workers` > 1), results in job order."""
    results: list[dict[str, Any] | None] = [None] * len(jobs)

    def done(i: int, result: dict[str, Any]) -> None:
        results[i] = result
        if progress is not None:
            progress(sum(r is not None for r in results), len(jobs), result["record"])

    if workers == 1 or len(jobs) == 1:
        _init_worker(params, method)
        for i, job in enumerate(jobs):
            done(i, _run_one(job))
        return results  # type: ignore[return-value]
    import multiprocessing

    # spawn, not fork: CasADi and BLAS threads do not survive a fork reliably.
    with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn"),
                             initializer=_init_worker, initargs=(params, method)) as pool:
        # Injected-leakage runs carry a pilot simulation: start them first so no worker idles at the end.
        order = sorted(range(len(jobs)), key=lambda i: jobs[i]["settings"].leakage <= 0)
        futures = {pool.submit(_run_one, jobs[i]): i for i in order}
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                error = fut.exception()
                if error is not None:
                    for other in pending:
                        other.cancel()
                    if isinstance(error, BrokenProcessPool):
                        raise ComputationError(
                            "a worker process died (killed, out of memory, or a script that starts a campaign "
                            "outside `if __name__ == '__main__':`, which spawned workers re-run)") from None
                    raise error
                done(futures[fut], fut.result())
    return results  # type: ignore[return-value]


def check_output(out: Path, overwrite: bool, workers: int) -> None:
    """The destination can take a campaign (absent or empty, unless `overwrite`) and `workers` is usable."""
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise BadInputError("workers", f"must be a whole number >= 1, got {workers!r}")
    if out.exists() and not out.is_dir():
        raise BadInputError(str(out), "exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise BadInputError(str(out), "exists and is not empty (choose another folder, or ask to overwrite it)")
    if not out.parent.is_dir():
        raise BadInputError(str(out), f"folder {str(out.parent)!r} does not exist")


def _move_into_place(tmp: Path, out: Path) -> None:
    """Rename the finished folder onto `out`; an older folder there is moved aside first, then deleted."""
    old = None
    if out.exists():
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _write_json(path: Path, obj: Any) -> None:
    from bench_data.results import to_jsonable

    path.write_text(json.dumps(to_jsonable(obj), indent=2, sort_keys=True) + "\n", encoding="utf-8")


def manifest(unit: UnitUnderTest, seed: int, runs: Sequence[RunSettings], config: CampaignConfig,
             records: Sequence[RunRecord]) -> dict[str, Any]:
    """The campaign manifest (`campaign.json`): deterministic (no times, no host names)."""
    from bench_data.results import dependency_versions

    return {
        "format": FORMAT,
        "unit": unit.describe(),
        "part_number": PART_NUMBER,
        "seed": seed,
        "settings": {
            "pressures": sorted({r.supply_fraction for r in runs if r.leakage == 0}),
            "leakage_pressures": sorted({r.supply_fraction for r in runs if r.leakage > 0}),
            "loads": sorted({r.load_fraction for r in runs if r.leakage == 0}),
            "leakages_lpm": sorted({r.leakage / LPM for r in runs}),
            "leakage_load": config.leakage_load,
            "duration": runs[0].duration,
            "sample_rate": config.acquisition.sample_rate,
            "method": config.method,
        },
        "acquisition": config.acquisition.describe(),
        "bench": dataclasses.asdict(config.bench),
        "procedure": dataclasses.asdict(config.procedure),
        "schedule": schedule(config.bench, config.procedure).to_dict(),
        "truth_files": [TRUTH_FILE, BENCH_TRUTH_FILE],
        "software": dependency_versions(("ehsa-workbench", "casadi", "numpy", "scipy", "pyarrow")),
        "runs": [dataclasses.asdict(r) for r in records],
    }


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """The manifest of a campaign folder."""
    path = Path(folder) / MANIFEST_FILE
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BadInputError(str(path), "no campaign manifest here") from None
    except json.JSONDecodeError as err:
        raise BadInputError(str(path), f"not valid JSON ({err.msg}, line {err.lineno})") from None
