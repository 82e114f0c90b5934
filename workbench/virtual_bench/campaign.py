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
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench_data.errors import BadInputError, ComputationError
from bench_data.paths import safe_name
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

#: `progress(finished, total, test_id)`, called as each run of a campaign completes.
Progress = Callable[[int, int, str], None]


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


# --- one run, as a task of the sweep engine ------------------------------------------------------------------

#: The unit's simulator, built once per worker process for each campaign context it meets.
_SIMULATORS: dict[str, Any] = {}


@dataclass(frozen=True, eq=False)
class CampaignTask:
    """One run of a campaign as a task of `workbench.sweep.run_sweep`: `task(**point)` for a point
    `{"index", "file", "settings", "metadata"}`; the unit, the configuration and the bench state it shares with
    every run travel with the task (pickled once per worker). `digest` keys them into every point."""

    params: Any
    method: str | None
    config: CampaignConfig
    state: Any
    seed: int
    digest: str

    def __repr__(self) -> str:  # part of every point's key: stable across processes and runs
        return f"CampaignTask({self.digest})"

    def __call__(self, *, index: int, file: str, settings: dict[str, Any], metadata: dict[str, Any]
                 ) -> dict[str, Any]:
        import tempfile

        from bench_data.io import write_run
        from workbench.virtual_bench.simulator import EHSASimulator

        if self.digest not in _SIMULATORS:
            _SIMULATORS[self.digest] = EHSASimulator(self.params, method=self.method)
        run = RunSettings(**settings)
        rng = np.random.default_rng(run_seed(self.seed, run.test_id))
        result = run_test(_SIMULATORS[self.digest], run, self.config.bench, self.config.acquisition,
                          self.config.procedure, self.state, rng, metadata)
        with tempfile.TemporaryDirectory() as scratch:  # the driver writes the campaign; a worker only computes
            path = write_run(result.run, Path(scratch) / file)
            data = path.read_bytes()
        extra = result.run.metadata.extra
        record = RunRecord(
            index=index, file=file, sha256=hashlib.sha256(data).hexdigest(), test_id=run.test_id,
            supply_fraction=run.supply_fraction, load_fraction=run.load_fraction,
            leakage_setting=run.leakage, leakage_setting_lpm=run.leakage / LPM,
            flowmeter_steady=float(extra.get("leakage_flowmeter_steady", float("nan"))),
            delta_p_steady=float(extra.get("leakage_delta_p_steady", float("nan"))),
            duration=run.duration, samples=len(result.run),
        )
        hidden = {"test_id": run.test_id, **dataclasses.asdict(result.conditions),
                  "restrictor_flow_steady": result.restrictor_flow,
                  "restrictor_adjustments": list(result.restrictor_log)}
        return {"record": dataclasses.asdict(record), "hidden": hidden, "data": data}


def _context_digest(unit: UnitUnderTest, config: CampaignConfig, seed: int) -> str:
    text = json.dumps({"unit": truth_text(unit.params), "config": repr(config), "seed": seed}, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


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
    scheduler: str | None = None,
) -> Campaign:
    """Generate and write a whole campaign of `unit` into the result folder `out` (see the module docstring).

    `pressures` and `loads` are fractions (0.85, 0.3), `leakages` m^3/s, `duration` s per run. The runs go
    through the sweep engine (`workbench.sweep.run_sweep`): `workers` worker processes of a local dask cluster
    (1: in this process), or the cluster at `scheduler` ("tcp://HOST:PORT"). `progress(done, total, record)` is
    called as each run completes. `out` is checked by `bench_data.results.check_output` (an earlier campaign
    is replaced only with `overwrite`). Leakage runs use `leakage_pressures` (default all).
    """
    from bench_data.results import ResultFolder

    config = config or CampaignConfig()
    runs = plan_for(config, pressures, loads, leakages, duration, leakage_pressures)
    check_workers(workers)
    folder = ResultFolder(out, command="bench generate", kind="bench-campaign", seed=seed, overwrite=overwrite,
                          config={"unit": unit.describe(), "runs": len(runs), "method": config.method})
    started = time.perf_counter()
    state = draw_bench_state(config.acquisition, config.bench, np.random.default_rng(bench_seed(seed)))
    width = len(str(len(runs) - 1))
    task = CampaignTask(unit.params, config.method, config, state, seed, _context_digest(unit, config, seed))
    points = [{
        "index": i, "file": f"run_{i:0{width}d}_{safe_name(s.test_id)}.parquet",
        "settings": dataclasses.asdict(s),
        "metadata": {"serial_number": unit.serial_number, "part_number": PART_NUMBER,
                     "extra": {"campaign_seed": seed}},
    } for i, s in enumerate(runs)]
    # Injected-leakage runs carry a pilot simulation: start them first so no worker idles at the end.
    order = sorted(range(len(points)), key=lambda i: runs[i].leakage <= 0)
    with folder as rf:
        results = _execute(task, [points[i] for i in order], rf.path / ".points", workers, scheduler, progress)
        results = sorted(results, key=lambda r: r["record"]["index"])
        for r in results:
            rf.file(r["record"]["file"]).write_bytes(r["data"])
        shutil.rmtree(rf.path / ".points", ignore_errors=True)
        records = tuple(RunRecord(**r["record"]) for r in results)
        _write_json(rf.file(MANIFEST_FILE), manifest(unit, seed, runs, config, records))
        rf.file(TRUTH_FILE).write_text(truth_text(unit.params), encoding="utf-8")
        _write_json(rf.file(BENCH_TRUTH_FILE), {**state.to_dict(), "runs": [r["hidden"] for r in results]})
        rf.write_summary({"unit": unit.describe(), "seed": seed, "runs": [dataclasses.asdict(r) for r in records]})
    return Campaign(Path(out), unit.describe(), seed, records, time.perf_counter() - started)


def _execute(task: CampaignTask, points: list[dict[str, Any]], store: Path, workers: int, scheduler: str | None,
             progress: Progress | None) -> list[dict[str, Any]]:
    """Run the points on the sweep engine; a run that keeps failing stops the campaign (`ComputationError`)."""
    from workbench.sweep import point_key, run_sweep

    test_ids = {point_key(p, task): p["settings"]["test_id"] for p in points}

    def report(p: Any) -> None:
        if progress is not None:
            progress(p.finished, p.total, test_ids.get(p.last_key, ""))

    where = scheduler if scheduler is not None else ("inline" if workers == 1 or len(points) == 1 else None)
    result = run_sweep(task, points, store, scheduler=where, workers=None if where else workers, retries=1,
                       progress=report)
    failed = [o for o in result if not o.ok]
    if failed:
        first = failed[0]
        raise ComputationError(f"run {first.point['settings']['test_id']} failed: {first.error}")
    return [o.value for o in result]


def check_workers(workers: int) -> None:
    """`workers` is a whole number >= 1."""
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise BadInputError("workers", f"must be a whole number >= 1, got {workers!r}")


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
        # a configured test sequence is listed; the seed's default block (an empty sequence) adds no key
        "procedure": {k: v for k, v in dataclasses.asdict(config.procedure).items() if k != "sequence" or v},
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
