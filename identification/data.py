"""Bench runs as the estimator sees them: uniform time grid, named SI channels, windowed and decimated.

`RunData.from_bench_run` is the only place that knows how a `bench_data.BenchRun` stores its channels, so a change
of that schema touches this module only.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bench_data.errors import BadInputError

if TYPE_CHECKING:
    from bench_data.run import BenchRun



@dataclass(frozen=True)
class RunData:
    """One run: `channels[name]` sampled on the uniform grid `time` (s), SI units."""

    name: str
    time: np.ndarray
    channels: Mapping[str, np.ndarray]
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def extra(self, key: str, default: Any = None) -> Any:
        """A metadata value, looked up in the metadata's `extra` table first."""
        extra = self.metadata.get("extra") or {}
        return extra.get(key, self.metadata.get(key, default))

    @property
    def dt(self) -> float:
        return float(self.time[1] - self.time[0])

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])

    def has(self, name: str) -> bool:
        return name in self.channels

    def matrix(self, names: Sequence[str]) -> np.ndarray:
        """Columns `names` as an (n, len(names)) array."""
        if not names:
            return np.zeros((len(self.time), 0))
        return np.column_stack([np.asarray(self.channels[n], dtype=float) for n in names])

    @classmethod
    def from_bench_run(cls, run: BenchRun, name: str | None = None) -> RunData:
        """Adapt a `bench_data.BenchRun`, named `name` or else by its test id (`BadInputError` without either)."""
        data = {str(k): np.asarray(v, dtype=float) for k, v in run.channels.items()}
        metadata = run.metadata.to_dict()
        label = name or run.metadata.test_id
        if not label:
            raise BadInputError("runs", "a run has no test_id in its metadata; name it (or read it from a file: "
                                "identification.read_runs names it by the file)")
        if "time" not in data:
            raise BadInputError(label, "has no 'time' channel")
        t = data.pop("time")
        return cls(name=label, time=t, channels=data, metadata=metadata)

    def window(self, start: float = 0.0, duration: float | None = None) -> RunData:
        """The part [start, start + duration] of the run, at its own rate, time restarting at 0."""
        t = self.time - self.time[0]
        stop = t[-1] if duration is None else min(t[-1], start + duration)
        keep = (t >= start - 1e-12) & (t <= stop + 1e-12)
        return RunData(self.name, t[keep] - t[keep][0],
                       {k: np.asarray(v, dtype=float)[keep] for k, v in self.channels.items()}, self.metadata)

    def factor(self, rate: float | None) -> int:
        """Block length that takes the run's sample rate down to about `rate` Hz (1: keep the rate)."""
        return 1 if rate is None else max(1, int(round(1.0 / (self.dt * rate))))


def block_mean(values: np.ndarray, k: int) -> np.ndarray:
    """Means over consecutive blocks of `k` rows (an anti-alias filter matched to decimation by `k`)."""
    values = np.asarray(values, dtype=float)
    m = len(values) // k
    return values[: m * k].reshape(m, k, *values.shape[1:]).mean(axis=1)


def unit_of(run: RunData) -> str | None:
    """The unit under test of a run: its metadata's `serial_number` (None when empty or absent)."""
    return str(run.metadata.get("serial_number") or "") or None


def check_same_unit(runs: Iterable[RunData]) -> str | None:
    """All runs come from one unit under test (by metadata), else `BadInputError` naming the first run of
    another unit."""
    first: RunData | None = None
    for run in runs:
        unit = unit_of(run)
        if unit is None:
            continue
        if first is None:
            first = run
        elif unit != unit_of(first):
            raise BadInputError(run.name, f"is from unit {unit!r} but {first.name} is from unit "
                                          f"{unit_of(first)!r}; fit one unit at a time")
    return unit_of(first) if first is not None else None


def require_channels(runs: Iterable[RunData], channels: Iterable[str], stage: str) -> None:
    """Every run has every channel the stage needs, else `BadInputError` naming the run and channel."""
    for run in runs:
        for ch in channels:
            if not run.has(ch):
                raise BadInputError(run.name, f"has no channel {ch!r}, which the {stage} stage needs")


def run_files(paths: Iterable[str | Path]) -> list[Path]:
    """Files as given; a folder stands for the bench run files in it (a campaign: its `run_*.parquet` files, else
    every `*.parquet`). A missing path or a folder without runs -> `BadInputError` naming it."""
    found: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            files = sorted(p.glob("run_*.parquet")) or sorted(p.glob("*.parquet"))
            if not files:
                raise BadInputError(str(p), "folder holds no bench run files (*.parquet)")
            found.extend(files)
        elif p.is_file():
            found.append(p)
        else:
            raise BadInputError(str(p), "no such file or folder")
    return _refuse_duplicates(found)


def _refuse_duplicates(files: list[Path]) -> list[Path]:
    """`files` unchanged, or `BadInputError` when one file (by its real path, or by identical bytes under
    another name) comes twice: it would weigh twice in the fit and count twice in the validation."""
    from bench_data.checksums import sha256_file

    by_path: dict[Path, Path] = {}
    by_digest: dict[str, Path] = {}
    for f in files:
        real = f.resolve()
        if real in by_path:
            raise BadInputError(str(f), f"given twice (also as {by_path[real]})")
        by_path[real] = f
        digest = sha256_file(f)
        if digest in by_digest:
            raise BadInputError(str(f), f"has the same content as {by_digest[digest]} (the same run given twice)")
        by_digest[digest] = f
    return files


def read_runs(paths: Iterable[str | Path]) -> list[RunData]:
    """Bench run files (any format `bench_data.io.read_run` reads) as `RunData`, named by their test id (or the
    file stem when that is empty or repeated); the file name is kept as `source_file` when the reader set none."""
    from bench_data.io import read_run

    runs: list[RunData] = []
    for path in map(Path, paths):
        bench = read_run(path)
        name = bench.metadata.test_id
        if not name or any(r.name == name for r in runs):
            name = path.stem
        run = RunData.from_bench_run(bench, name)
        if not run.metadata.get("source_file"):
            run = RunData(run.name, run.time, run.channels, {**run.metadata, "source_file": path.name})
        runs.append(run)
    return runs
