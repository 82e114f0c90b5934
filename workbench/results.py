"""Result folders: what every command writes and what `workbench report` reads.

A result folder holds `manifest.json` (command, configuration, seed, software and dependency versions, SHA-256 of
every input file), `summary.json` (the headline numbers), data as Parquet and figures as SVG and PNG. It is
written under a temporary name next to its destination and renamed into place only when complete, so a failed
command leaves nothing behind.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from bench_data.atomic import write_text_atomic
from bench_data.checksums import SELF_DIGEST_KEY, manifest_digest, sha256_file

#: Distributions whose versions go into every manifest (and `workbench --version`).
TRACKED_DISTRIBUTIONS = (
    "ehsa-workbench", "casadi", "numpy", "scipy", "cvxpy", "osqp", "clarabel", "scikit-learn",
    "control", "matplotlib", "pyarrow", "pandas", "typst", "dask", "pint", "pydantic", "typer", "scikit-sundae",
)

MANIFEST = "manifest.json"
SUMMARY = "summary.json"


def dependency_versions(names: Iterable[str] = TRACKED_DISTRIBUTIONS) -> dict[str, str]:
    """Installed version of each distribution, or "not installed"."""
    versions = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def git_commit() -> str:
    """Commit of the source tree the workbench runs from ("unknown" outside a git checkout)."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    commit = out.stdout.strip()
    if out.returncode != 0 or not commit:
        return "unknown"
    dirty = subprocess.run(
        ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
        capture_output=True, text=True, timeout=5,
    ).stdout.strip()
    return commit + ("-dirty" if dirty else "")


def to_jsonable(obj: Any) -> Any:
    """Plain JSON types from numpy scalars/arrays, dataclasses, paths; NaN/inf become None."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(dataclasses.asdict(obj))
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path: str | Path, obj: Any) -> None:
    """Write `obj` as sorted, indented JSON (deterministic bytes)."""
    write_text_atomic(path, json.dumps(to_jsonable(obj), indent=2, sort_keys=True) + "\n")


def read_json(path: str | Path) -> Any:
    return json.loads(Path(path).read_text(encoding="utf-8"))


def _created_timestamp() -> str:
    """ISO time of creation; SOURCE_DATE_EPOCH (reproducible-builds convention) fixes it."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    when = (
        _dt.datetime.fromtimestamp(int(epoch), tz=_dt.UTC) if epoch else _dt.datetime.now(tz=_dt.UTC)
    )
    return when.replace(microsecond=0).isoformat()


class ResultFolder:
    """Context manager that builds a result folder atomically.

    >>> with ResultFolder("out/sim", command="simulate", config={...}, inputs=[...]) as rf:
    ...     rf.write_summary({...}); rf.save_figure(fig, "response")

    Inside the block files go to a hidden temporary folder next to `out`; on a clean exit the manifest is
    written and the folder renamed to `out` (replacing an older result there). On an exception it is deleted.
    """

    def __init__(
        self,
        out: str | Path,
        *,
        command: str,
        config: Mapping[str, Any] | None = None,
        seed: int | None = None,
        inputs: Iterable[str | Path] = (),
        kind: str | None = None,
    ):
        self.out = Path(out)
        self.command = command
        self.kind = kind or command.split()[0]
        self.config = dict(config or {})
        self.seed = seed
        self.inputs = [Path(p) for p in inputs]
        self.path: Path | None = None

    def __enter__(self) -> ResultFolder:
        parent = self.out.resolve().parent
        parent.mkdir(parents=True, exist_ok=True)
        self.path = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.tmp-", dir=parent))
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self.path is not None
        if exc_type is not None:
            shutil.rmtree(self.path, ignore_errors=True)
            return
        manifest = self.manifest()
        # The folder's own files and their SHA-256, so that a report can verify every file it cites.
        manifest["files"] = {f.relative_to(self.path).as_posix(): sha256_file(f)
                             for f in sorted(self.path.rglob("*")) if f.is_file() and f.name != MANIFEST}
        manifest = to_jsonable(manifest)
        manifest[SELF_DIGEST_KEY] = manifest_digest(manifest)
        write_json(self.path / MANIFEST, manifest)
        old = None
        if self.out.exists():
            old = self.out.with_name(f".{self.out.name}.old-{os.getpid()}")
            self.out.rename(old)
        self.path.rename(self.out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        self.path = self.out

    def manifest(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "command": self.command,
            "argv": sys.argv,
            "config": self.config,
            "seed": self.seed,
            "created": _created_timestamp(),
            "software": {
                "workbench": _workbench_version(),
                "git_commit": git_commit(),
                "python": platform.python_version(),
                "os": platform.platform(),
                "dependencies": dependency_versions(),
            },
            "inputs": {str(p): sha256_file(p) for p in self.inputs},
        }

    def file(self, name: str) -> Path:
        """Path of a file inside the folder being written."""
        assert self.path is not None, "use ResultFolder as a context manager"
        target = self.path / name
        if self.path.resolve() not in target.resolve().parents:  # a name from data must not leave the folder
            raise ValueError(f"file name {name!r} does not stay inside the result folder")
        target.parent.mkdir(parents=True, exist_ok=True)
        return target

    def write_summary(self, summary: Mapping[str, Any]) -> None:
        write_json(self.file(SUMMARY), {"kind": self.kind, **summary})

    def write_json(self, name: str, obj: Any) -> None:
        write_json(self.file(name), obj)

    def write_table(self, name: str, columns: Mapping[str, Any]) -> Path:
        """Write named columns (equal-length arrays) as a Parquet file `name.parquet`."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({k: np.asarray(v) for k, v in columns.items()})
        target = self.file(f"{name}.parquet")
        pq.write_table(table, target)
        return target

    def save_figure(self, fig: Any, name: str) -> list[Path]:
        """Save a matplotlib figure as `name.svg` and `name.png`, without timestamps (deterministic)."""
        import matplotlib

        paths = []
        with matplotlib.rc_context({"svg.hashsalt": "ehsa-workbench"}):
            for ext, meta in (("svg", {"Date": None}), ("png", {"Software": None})):
                target = self.file(f"{name}.{ext}")
                fig.savefig(target, format=ext, dpi=150, bbox_inches="tight", metadata=meta)
                paths.append(target)
        return paths


def _workbench_version() -> str:
    from workbench import __version__

    return __version__
