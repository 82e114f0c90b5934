"""Reading result folders from disk: the only input of a report.

A result folder (see `bench_data.results`) must hold a `manifest.json` with at least `kind`, `command` and
`software`, and a `summary.json` whose `kind` matches. Everything else (Parquet tables, figures, logs) is
optional and looked up by name. A folder that breaks these rules is a `BadInputError` naming the file and key.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from bench_data.errors import BadInputError
from bench_data.paths import inside

MANIFEST = "manifest.json"
SUMMARY = "summary.json"

#: manifest key -> JSON type it must have when present; the first three are required.
_MANIFEST_KEYS: dict[str, type | tuple[type, ...]] = {
    "kind": str,
    "command": str,
    "software": dict,
    "config": dict,
    "inputs": dict,
    "created": str,
    "seed": (int, type(None)),
}
_REQUIRED = ("kind", "command", "software")


@dataclass(frozen=True)
class Folder:
    """One result folder as read from disk."""

    path: Path
    manifest: dict[str, Any]
    summary: dict[str, Any]

    @property
    def kind(self) -> str:
        return self.manifest["kind"]

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def label(self) -> str:
        """How the document names this folder: its directory name and kind."""
        return f"{self.name} ({self.kind})"

    @cached_property
    def files(self) -> tuple[Path, ...]:
        """Every file in the folder (recursively), sorted, hidden files excluded."""
        return tuple(
            sorted(p for p in self.path.rglob("*") if p.is_file() and not p.name.startswith("."))
        )

    def file(self, name: str) -> Path | None:
        """`name` inside the folder if it exists; a name that leads outside the folder is a `BadInputError`."""
        candidate = inside(self.path, name, key=name)
        return candidate if candidate.is_file() else None

    def figure(self, stem: str) -> Path | None:
        """The SVG of figure `stem` (vector, preferred) or its PNG."""
        return self.file(f"{stem}.svg") or self.file(f"{stem}.png")

    def figure_stems(self) -> list[str]:
        """Stems of every figure in the folder (files ending in .svg or .png), sorted."""
        return sorted({p.stem for p in self.path.iterdir() if p.suffix in (".svg", ".png")})


def _read_json_object(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise BadInputError(path, "missing (not a result folder?)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise BadInputError(path, "not UTF-8 text") from None
    except json.JSONDecodeError as err:
        raise BadInputError(path, f"malformed JSON at line {err.lineno} column {err.colno}: {err.msg}") from None
    except RecursionError:
        raise BadInputError(path, "JSON nested too deeply") from None
    if not isinstance(data, dict):
        raise BadInputError(path, f"expected a JSON object, found {type(data).__name__}")
    return data


def _check_manifest(path: Path, manifest: Mapping[str, Any]) -> None:
    for key in _REQUIRED:
        if key not in manifest:
            raise BadInputError(path, f"key '{key}' missing")
    for key, expected in _MANIFEST_KEYS.items():
        if key in manifest and not isinstance(manifest[key], expected):
            names = " or ".join(
                t.__name__ for t in (expected if isinstance(expected, tuple) else (expected,))
            ).replace("NoneType", "null").replace("dict", "object").replace("str", "string")
            raise BadInputError(path, f"key '{key}' must be {names}")
    if not manifest["kind"].strip():
        raise BadInputError(path, "key 'kind' is empty")


def load_folder(path: str | Path) -> Folder:
    """Read and check one result folder."""
    folder = Path(path)
    if not folder.exists():
        raise BadInputError(folder, "no such result folder")
    if not folder.is_dir():
        raise BadInputError(folder, "not a directory (a result folder is expected)")
    manifest_path = folder / MANIFEST
    manifest = _read_json_object(manifest_path)
    _check_manifest(manifest_path, manifest)
    summary_path = folder / SUMMARY
    summary = _read_json_object(summary_path)
    if "kind" not in summary:
        raise BadInputError(summary_path, "key 'kind' missing")
    if summary["kind"] != manifest["kind"]:
        raise BadInputError(
            summary_path, f"kind '{summary['kind']}' does not match the manifest's '{manifest['kind']}'"
        )
    return Folder(path=folder.resolve(), manifest=manifest, summary=summary)


def load_folders(paths: list[str | Path] | tuple[str | Path, ...]) -> tuple[Folder, ...]:
    """Read every folder; at least one is needed, and none twice."""
    if not paths:
        raise BadInputError("RESULT_DIR", "no result folder given")
    folders = tuple(load_folder(p) for p in paths)
    seen: dict[Path, Path] = {}
    for given, folder in zip(paths, folders, strict=True):
        if folder.path in seen:
            raise BadInputError(given, "given twice")
        seen[folder.path] = Path(given)
    return folders
