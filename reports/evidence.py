"""Verifying a result folder's evidence before a report cites it.

A report is only as good as the files it reads. Every result folder's `manifest.json` records the SHA-256 of
each input file (`inputs`: path -> digest), of each of the folder's own files (`files`: relative path ->
digest) and of its own content (`manifest_sha256`, see `bench_data.checksums.manifest_digest`). Before a
document is built, `verify_folder` checks all three:

- every file listed in `files` exists inside the folder and has the recorded digest;
- every file in the folder (hidden files excepted) is listed in `files` (an added figure would be shown);
- every input listed in `inputs` exists (a relative path is taken from the current directory, then from the
  folder's parent) and has the recorded digest;
- the manifest's own digest matches its content.

A problem is a `BadInputError` naming the file, unless the caller allows modified evidence: then each problem
is returned as an `EvidenceProblem`, which the document lists prominently (summary sheet and deviations).
A folder written before manifests recorded `files` cannot be verified: the same rule applies to it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from bench_data.checksums import SELF_DIGEST_KEY, manifest_digest, sha256_file
from bench_data.errors import BadInputError
from bench_data.paths import inside
from reports.folders import MANIFEST, Folder

_HEX64 = re.compile(r"[0-9a-f]{64}")


@dataclass(frozen=True)
class EvidenceProblem:
    """One file of a folder that could not be verified."""

    folder: str  # the folder's name
    file: str  # the file (as the manifest names it)
    problem: str  # what is wrong


def _problems(folder: Folder) -> list[tuple[Path | str, str]]:
    manifest = folder.manifest
    found: list[tuple[Path | str, str]] = []
    mpath = folder.path / MANIFEST
    recorded = manifest.get(SELF_DIGEST_KEY)
    if recorded is None:
        found.append((mpath, f"records no '{SELF_DIGEST_KEY}' (written before manifests were checksummed)"))
    else:
        try:
            actual = manifest_digest(manifest)
        except ValueError:  # NaN or infinity in the manifest
            actual = ""
        if recorded != actual:
            found.append((mpath, "content does not match its recorded SHA-256 (modified after it was written)"))
    files = manifest.get("files")
    recorded_files = files is not None
    if files is None:
        found.append((mpath, "lists none of the folder's own files (written before manifests recorded them); "
                             "the folder cannot be verified"))
        files = {}
    elif not isinstance(files, dict):
        raise BadInputError(mpath, "key 'files' must be an object (relative path -> SHA-256)")
    listed: set[Path] = set()
    for name, digest in sorted(files.items()):
        target = inside(folder.path, name, key=f"{MANIFEST}: files")
        listed.add(target)
        found += _check_file(target, digest, f"{folder.path}/{name}")
    for path in folder.files:
        if recorded_files and path.resolve() not in listed and path.name != MANIFEST:
            found.append((path, "not listed in the manifest's 'files' (added after the folder was written)"))
    inputs = manifest.get("inputs") or {}
    for name, digest in sorted(inputs.items()):
        candidates = [Path(name)] if Path(name).is_absolute() else [Path(name), folder.path.parent / name]
        target = next((c for c in candidates if c.is_file()), candidates[0])
        where = "" if Path(name).is_absolute() else \
            f" (a relative path: looked for from the current directory and from {folder.path.parent})"
        found += [(shown, what + (where if "missing" in what else ""))
                  for shown, what in _check_file(target, digest, name, what="input file")]
    return found


def _check_file(path: Path, digest: object, shown: str, what: str = "file") -> list[tuple[Path | str, str]]:
    if not isinstance(digest, str) or not _HEX64.fullmatch(digest):
        return [(shown, f"manifest records no valid SHA-256 for this {what} ({digest!r})")]
    if not path.is_file():
        return [(shown, f"{what} listed in the manifest is missing")]
    try:
        actual = sha256_file(path)
    except OSError as err:
        return [(shown, f"cannot read the {what}: {err.strerror or err}")]
    if actual != digest:
        return [(shown, f"{what} does not match its SHA-256 in the manifest (modified after the folder was "
                        "written)")]
    return []


def verify_folder(folder: Folder, *, allow_modified: bool = False) -> tuple[EvidenceProblem, ...]:
    """Check every file and input the manifest of `folder` lists against its SHA-256 (module docstring).

    Parameters
    ----------
    folder
        A folder read by `reports.folders.load_folder`.
    allow_modified
        False (default): the first problem is a `BadInputError` naming the file. True: every problem is
        returned, for the document to list.

    Returns
    -------
    tuple of EvidenceProblem
        Empty when the folder verifies.
    """
    problems = _problems(folder)
    if problems and not allow_modified:
        where, what = problems[0]
        raise BadInputError(where, f"{what}; result folder '{folder.name}' refused (not verified)")
    return tuple(EvidenceProblem(folder.name, str(where), what) for where, what in problems)
