"""Result folders: what every command writes and what `workbench report` reads.

A result folder holds `manifest.json` (command, configuration, seed, software and dependency versions, SHA-256 of
every input file and of every file of the folder, recorded warnings), `summary.json` (the headline numbers),
data as Parquet and figures as SVG and PNG. It is written under a temporary name next to its destination and
renamed into place only when complete, so a failed command leaves nothing behind; `check_output` says what an
existing destination may be (the workbench never replaces what it did not write).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import errno
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterable, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from bench_data.atomic import write_text_atomic
from bench_data.checksums import SELF_DIGEST_KEY, manifest_digest, sha256_file
from bench_data.errors import BadInputError, EnvironmentProblem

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


# --- the output policy: what `out` may be, and how a folder gets there ------------------------------------

_TMP_TAG = ".tmp-"  # `.<name>.tmp-<pid>-<random>`: a folder being written, by process <pid>
_OLD_TAG = ".old-"  # `.<name>.old-<pid>-<random>`: an earlier result moved aside, about to be deleted
_LOCK_TAG = ".lock"  # `.<name>.lock`: holds the pid of the process writing <name>


def is_result_folder(path: str | Path) -> bool:
    """Whether `path` is a folder the workbench wrote (its manifest names a kind and the workbench version)."""
    manifest = Path(path) / MANIFEST
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and "kind" in data and "workbench" in (data.get("software") or {})


def check_output(out: str | Path, inputs: Iterable[str | Path] = (), *, overwrite: bool = False) -> Path:
    """Refuse (`BadInputError`, before any work) an `out` that the workbench may not replace.

    `out` may be absent (missing parent folders are created), an empty folder, or, with `overwrite`, a result
    folder the workbench wrote. A file, a folder of anything else (a user's documents, the input folder), a
    folder containing an input, or the working folder or one of its parents is refused: the workbench never
    deletes what it did not write.
    """
    out = Path(out)
    where = str(out)
    resolved = out.resolve()
    ancestor = next(a for a in resolved.parents if a.exists())
    if not ancestor.is_dir():
        raise BadInputError(where, f"{str(ancestor)!r} is a file, not a folder to write into")
    cwd = Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents:
        raise BadInputError(where, "is the working folder or one of its parents; name a new folder to write")
    for item in inputs:
        source = Path(item).resolve()
        if source == resolved or resolved in source.parents:
            raise BadInputError(where, f"contains the input {str(item)!r}; name another folder to write")
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise BadInputError(where, "exists and is not a folder; refusing to replace it")
    if out.is_dir() and any(out.iterdir()):
        if not is_result_folder(out):
            raise BadInputError(where, "exists and is not a result folder of the workbench; refusing to touch it")
        if not overwrite:
            raise BadInputError(where, "holds an earlier result (replaced only when overwriting is asked for)")
    return out


def check_output_file(target: str | Path, inputs: Iterable[str | Path] = (), *, overwrite: bool = False) -> Path:
    """The file form of `check_output` (one written file, e.g. a converted run): `target` may be absent (missing
    parent folders are the caller's to create when it writes) or, with `overwrite`, an existing regular file; a
    folder, a symbolic link, a path under a file or one of the `inputs` is refused (`BadInputError` naming
    `target`), before any work."""
    target = Path(target)
    where = str(target)
    if target.is_symlink() or target.is_dir():
        raise BadInputError(where, "is a folder or a link, not a file to write")
    ancestor = next(a for a in target.resolve().parents if a.exists())
    if not ancestor.is_dir():
        raise BadInputError(where, f"{str(ancestor)!r} is a file, not a folder to write into")
    for item in inputs:
        if Path(item).resolve() == target.resolve():
            raise BadInputError(where, "is the input file; name another file to write")
    if target.exists() and not overwrite:
        raise BadInputError(where, "exists (replaced only when overwriting is asked for)")
    return target


def _environment(out: Path, err: OSError) -> EnvironmentProblem:
    """One line for a disk that refused the result: full, read-only, no permission."""
    reason = {errno.ENOSPC: "the disk is full", errno.EROFS: "the disk is read-only",
              errno.EACCES: "permission denied", errno.EDQUOT: "the disk quota is exceeded"}
    what = reason.get(err.errno or 0, err.strerror or type(err).__name__)
    return EnvironmentProblem(str(out), f"cannot write the result folder ({what}); nothing was written")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _pid_of(name: str, stem: str, tag: str) -> int | None:
    rest = name.removeprefix(f".{stem}{tag}")
    head = rest.split("-", 1)[0]
    return int(head) if head.isdigit() else None


def clean_stale(out: Path) -> None:
    """Remove temporary and moved-aside folders of `out` left by processes that died (kill -9, power loss)."""
    parent = out.resolve().parent
    for tag in (_TMP_TAG, _OLD_TAG):
        for entry in parent.glob(f".{out.name}{tag}*"):
            pid = _pid_of(entry.name, out.name, tag)
            if pid is not None and pid != os.getpid() and not _pid_alive(pid):
                shutil.rmtree(entry, ignore_errors=True)


class _OutputLock:
    """An exclusive claim on `out` for one process: a second writer fails at once with a clear message."""

    def __init__(self, out: Path):
        self.path = out.resolve().parent / f".{out.name}{_LOCK_TAG}"

    def acquire(self) -> None:
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = int(self.path.read_text().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and _pid_alive(pid):
                    raise BadInputError(str(self.path.with_name(self.path.name[1:-len(_LOCK_TAG)])),
                                        f"is being written by another workbench process (pid {pid})") from None
                self.path.unlink(missing_ok=True)  # a dead writer's claim
                continue
            with os.fdopen(fd, "w") as handle:
                handle.write(str(os.getpid()))
            return
        raise BadInputError(str(self.path), "cannot claim the output folder")

    def release(self) -> None:
        self.path.unlink(missing_ok=True)


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o777 & ~mask


def replace_folder(tmp: Path, out: Path) -> None:
    """Rename the finished folder `tmp` onto `out`; an earlier result there is moved aside, then deleted."""
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}{_OLD_TAG}{os.getpid()}-", dir=out.resolve().parent))
        os.replace(out, old / out.name)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def folder_files(folder: Path) -> dict[str, str]:
    """SHA-256 of every file below `folder` but its manifest, by relative POSIX path (sorted)."""
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST)
    return {p.relative_to(folder).as_posix(): sha256_file(p) for p in files}


class ResultFolder:
    """Context manager that builds a result folder atomically, under the output policy of `check_output`.

    >>> with ResultFolder("out/sim", command="simulate", config={...}, inputs=[...]) as rf:
    ...     rf.write_summary({...}); rf.save_figure(fig, "response")

    Construction checks `out` (so call it before the work starts). Inside the block files go to a hidden
    temporary folder next to `out`; on a clean exit the manifest (with the SHA-256 of every input and of every
    file written) goes in and the folder is renamed to `out`. On an exception, or if the process dies, nothing
    is left at `out` and the temporary folder is removed (now, or by the next command writing there).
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
        overwrite: bool = False,
    ):
        self.out = Path(out)
        self.command = command
        self.kind = kind or command.split()[0]
        self.config = dict(config or {})
        self.seed = seed
        self.inputs = [Path(p) for p in inputs]
        self.overwrite = overwrite
        self.warnings: list[str] = []
        self.path: Path | None = None
        check_output(self.out, self.inputs, overwrite=overwrite)
        self._lock = _OutputLock(self.out)

    def __enter__(self) -> ResultFolder:
        check_output(self.out, self.inputs, overwrite=self.overwrite)
        parent = self.out.resolve().parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self._lock.acquire()
        except OSError as err:
            raise _environment(self.out, err) from None
        try:
            clean_stale(self.out)
            self.path = Path(tempfile.mkdtemp(prefix=f".{self.out.name}{_TMP_TAG}{os.getpid()}-", dir=parent))
            os.chmod(self.path, _umask_mode())  # mkdtemp's 0700 would hide results from colleagues
        except OSError as err:
            self._lock.release()
            raise _environment(self.out, err) from None
        except BaseException:
            self._lock.release()
            raise
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self.path is not None
        try:
            if exc_type is not None:
                shutil.rmtree(self.path, ignore_errors=True)
                if issubclass(exc_type, OSError):
                    raise _environment(self.out, exc) from None  # e.g. a full disk while writing the results
                return
            try:
                manifest = to_jsonable(self.manifest())
                manifest[SELF_DIGEST_KEY] = manifest_digest(manifest)  # reports.evidence checks it
                write_json(self.path / MANIFEST, manifest)
                replace_folder(self.path, self.out)
            except OSError as err:
                shutil.rmtree(self.path, ignore_errors=True)
                raise _environment(self.out, err) from None
            except BaseException:
                shutil.rmtree(self.path, ignore_errors=True)
                raise
            self.path = self.out
        finally:
            self._lock.release()

    def manifest(self) -> dict[str, Any]:
        assert self.path is not None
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
            "files": folder_files(self.path),
            "warnings": list(self.warnings),
        }

    def warn(self, message: str) -> None:
        """Record a warning (a defaulted value, a fallback) in the manifest of this folder."""
        self.warnings.append(message)

    def file(self, name: str) -> Path:
        """Path of a file inside the folder being written; a `name` that would leave the folder is refused."""
        assert self.path is not None, "use ResultFolder as a context manager"
        target = (self.path / name).resolve()
        if self.path.resolve() not in target.parents:
            raise BadInputError(name, "file name leaves the result folder")
        target.parent.mkdir(parents=True, exist_ok=True)
        return target

    def write_summary(self, summary: Mapping[str, Any]) -> None:
        write_json(self.file(SUMMARY), {"kind": self.kind, **summary})

    def write_json(self, name: str, obj: Any) -> None:
        write_json(self.file(name), obj)

    def write_table(self, name: str, columns: Mapping[str, Any], *, units: Mapping[str, str] | None = None,
                    compression: str | None = None) -> Path:
        """Write named columns (equal-length arrays) as a Parquet file `name.parquet`.

        `units` ({column: unit}) goes into each field's metadata (key `unit`); `compression` is a Parquet codec
        ("zstd", ...; default pyarrow's).
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({k: np.asarray(v) for k, v in columns.items()})
        if units:
            fields = [f.with_metadata({"unit": units[f.name]}) if f.name in units else f for f in table.schema]
            table = table.cast(pa.schema(fields))
        target = self.file(f"{name}.parquet")
        pq.write_table(table, target, **({"compression": compression} if compression else {}))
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


def amend_result_folder(folder: str | Path, name: str, write: Callable[[Path], None], *, command: str,
                        config: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Add or replace the subfolder `name` of a finished result folder and re-sign its manifest.

    The one way a later step extends a result folder (`workbench doe analyze` writes `analysis/`), so that the
    folder stays verifiable evidence (`reports.evidence`). The folder's manifest and every file it lists outside
    `name` must verify first: a modified or extended folder is refused (`BadInputError`), never re-signed.
    `write(path)` fills a fresh hidden folder; only when it returns does that folder replace `folder/name`.
    The manifest's `files` are then recomputed, the step is recorded under `amendments` (command, config,
    created, workbench version, the files it wrote) and the manifest re-signed. On an exception in `write` the
    folder is left as it was.

    Returns
    -------
    dict
        The new manifest.
    """
    folder = Path(folder)
    mpath = folder / MANIFEST
    if not is_result_folder(folder):
        raise BadInputError(str(folder), "is not a result folder the workbench wrote (no manifest)")
    if Path(name).name != name or name.startswith(".") or name == MANIFEST:
        raise BadInputError(name, "must be a plain subfolder name")
    lock = _OutputLock(folder)
    lock.acquire()
    try:
        manifest = _verified_manifest(folder, f"{name}/")
        tmp = Path(tempfile.mkdtemp(prefix=f".{name}{_TMP_TAG}{os.getpid()}-", dir=folder))
        os.chmod(tmp, _umask_mode())
        try:
            write(tmp)
            replace_folder(tmp, folder / name)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        files = folder_files(folder)
        written = sorted(k for k in files if k.startswith(f"{name}/"))
        amendment = {"command": command, "config": dict(config or {}), "created": _created_timestamp(),
                     "workbench": _workbench_version(), "files": written}
        manifest = {k: v for k, v in manifest.items() if k != SELF_DIGEST_KEY}
        manifest = to_jsonable({**manifest, "files": files,
                                "amendments": [*(manifest.get("amendments") or []), amendment]})
        manifest[SELF_DIGEST_KEY] = manifest_digest(manifest)
        write_json(mpath, manifest)
    finally:
        lock.release()
    return manifest


def _verified_manifest(folder: Path, skip: str) -> dict[str, Any]:
    """The folder's manifest once it and every (non-hidden) file it lists outside `skip` verify; else the first
    problem as a `BadInputError`."""
    mpath = folder / MANIFEST
    manifest = read_json(mpath)
    if manifest.get(SELF_DIGEST_KEY) != manifest_digest(manifest):
        raise BadInputError(str(mpath), "content does not match its recorded SHA-256 (modified after it was "
                                        "written); the folder is not amended")

    def kept(rel: str) -> bool:
        return not rel.startswith(skip) and not any(part.startswith(".") for part in rel.split("/"))

    listed = {k: v for k, v in (manifest.get("files") or {}).items() if kept(k)}
    actual = {k: v for k, v in folder_files(folder).items() if kept(k)}
    for rel in sorted(set(listed) | set(actual)):
        if rel not in actual:
            raise BadInputError(str(folder / rel), "listed in the manifest but missing; the folder is not amended")
        if rel not in listed:
            raise BadInputError(str(folder / rel), "not listed in the manifest (added after the folder was "
                                                   "written); the folder is not amended")
        if listed[rel] != actual[rel]:
            raise BadInputError(str(folder / rel), "does not match its SHA-256 in the manifest (modified after "
                                                   "the folder was written); the folder is not amended")
    return manifest


def _workbench_version() -> str:
    try:
        return metadata.version("ehsa-workbench")
    except metadata.PackageNotFoundError:
        return "unknown"


def read_table(path: str | Path, columns: Iterable[str] = ()) -> Any:
    """A Parquet table of a result folder as a pandas DataFrame, with `columns` required; a missing, damaged or
    incomplete table is a one-line `BadInputError` naming the file."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise BadInputError(str(path), "not found")
    try:
        table = pd.read_parquet(path)
    except Exception as err:  # pyarrow raises several types for a damaged file
        raise BadInputError(str(path), f"not a readable Parquet file ({type(err).__name__})") from None
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise BadInputError(str(path), f"missing column(s) {', '.join(missing)}")
    return table
