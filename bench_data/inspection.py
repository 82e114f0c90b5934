"""What `workbench bench inspect` shows about a bench file: its channels (engineering units, min/max), rate,
duration, metadata and validation verdict, as a frozen, JSON-serialisable `FileReport`."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bench_data.channels import CHANNELS
from bench_data.errors import BadInputError
from bench_data.io import FORMATS, file_format, read_run


@dataclass(frozen=True)
class ChannelSummary:
    name: str
    unit: str  # engineering unit of min and max
    minimum: float
    maximum: float
    description: str


@dataclass(frozen=True)
class FileReport:
    """The inspection of one file. `problems` are one-line errors; the file is usable when it has none."""

    file: str
    format: str
    samples: int = 0
    sample_rate: float = float("nan")  # Hz
    duration: float = float("nan")  # s
    channels: tuple[ChannelSummary, ...] = ()
    metadata: dict[str, Any] = field(default_factory=dict)
    problems: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()  # what the reader assumed (a defaulted metadata field)
    channel_map: str = ""  # the channel map applied: "" none, else "PATH (sidecar)" or "PATH (given)"

    @property
    def valid(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import asdict

        out = asdict(self)
        out["valid"] = self.valid
        return out


def inspect_file(path: str | Path, channel_map: Any = None, resample: float | None = None) -> FileReport:
    """Read and validate one file; a file that cannot be read gives a report with that one problem."""
    from bench_data.io import applied_channel_map
    from bench_data.validation import validate_run

    where = str(path)
    try:
        fmt = file_format(path)
        applied = applied_channel_map(path, channel_map)
        run = read_run(path, channel_map=channel_map, resample=resample, validate=False)
    except BadInputError as err:
        fmt = FORMATS.get(Path(path).suffix.lower(), "unknown")
        return FileReport(where, fmt, problems=(str(err),))
    from bench_data.units import from_si

    summaries = []
    for name in run.names:
        channel = CHANNELS[name]
        values = from_si(run[name], channel.eng_unit)
        finite = values[np.isfinite(values)]
        lo, hi = (float(finite.min()), float(finite.max())) if len(finite) else (math.nan, math.nan)
        summaries.append(ChannelSummary(name, channel.eng_unit, lo, hi, channel.description))
    problems = tuple(str(p) for p in validate_run(run, where, strict=False))
    return FileReport(
        where, fmt, len(run), run.sample_rate, run.duration, tuple(summaries), run.metadata.to_dict(), problems,
        run.warnings, applied,
    )


def is_sidecar(path: Path) -> bool:
    """A `run.toml` next to a bench file `run.<suffix>` (read with it, not on its own)."""
    return path.suffix.lower() == ".toml" and any(path.with_suffix(s).is_file() for s in FORMATS)


@dataclass(frozen=True)
class Skipped:
    """A path `expand` did not inspect, and why (a sidecar, not a bench file, a folder beyond the depth)."""

    path: Path
    reason: str


def expand(paths: Iterable[str | Path], depth: int = 3) -> tuple[list[Path], list[Skipped]]:
    """Files to inspect and what was skipped. A folder stands for the bench files in it and in its subfolders
    down to `depth` levels (1: the folder's own files only), sorted; a sidecar (`run.toml` of `run.csv`), a file
    of another type and a folder deeper than `depth` are skipped with their reason."""
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise BadInputError("depth", f"must be a whole number of levels, at least 1, got {depth!r}")
    files: list[Path] = []
    skipped: list[Skipped] = []

    def walk(folder: Path, level: int) -> None:
        for child in sorted(folder.iterdir()):
            if child.is_dir():
                if level < depth:
                    walk(child, level + 1)
                else:
                    skipped.append(Skipped(child, f"a folder below depth {depth}"))
            elif child.suffix.lower() in FORMATS:
                files.append(child)
            elif is_sidecar(child):
                skipped.append(Skipped(child, "sidecar of a bench file, read with it"))
            elif not child.name.startswith("."):
                skipped.append(Skipped(child, "not a bench file"))

    for item in paths:
        p = Path(item)
        if p.is_dir():
            walk(p, 1)
        elif is_sidecar(p):
            skipped.append(Skipped(p, "sidecar of a bench file, read with it"))
        else:
            files.append(p)
    return files, skipped


def inspect_files(paths: Sequence[str | Path], *, channel_map: Any = None,
                  resample: float | None = None) -> list[FileReport]:
    """A `FileReport` of each bench file (an unreadable or invalid file gives a report with problems)."""
    return [inspect_file(p, channel_map=channel_map, resample=resample) for p in paths]


def inspect_to_folder(paths: Sequence[str | Path], out: str | Path, *, channel_map: Any = None,
                      resample: float | None = None, overwrite: bool = False) -> list[FileReport]:
    """Inspect bench files and, if every one is valid, write a `bench-inspect` result folder `out`.

    The layout is the one reports/SCHEMAS.md documents. `out` is checked (see `bench_data.results.check_output`)
    before any file is read; with an invalid file nothing is written (a bad file is bad input).
    """
    from bench_data.results import ResultFolder

    config = {"files": [str(p) for p in paths], "resample_hz": resample}
    folder = ResultFolder(out, command="bench inspect", kind="bench-inspect", config=config, inputs=paths,
                          overwrite=overwrite)
    reports = inspect_files(paths, channel_map=channel_map, resample=resample)
    if all(r.valid for r in reports):
        with folder as rf:
            for warning in (w for r in reports for w in r.warnings):
                rf.warn(warning)
            rf.write_summary({"runs": [r.to_dict() for r in reports], "valid": True})
    return reports
