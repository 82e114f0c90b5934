"""Reading an engineer's TOML file (requirements, document data): `bench_data.tomlfile.read_toml`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bench_data.tomlfile import read_toml as _read_toml


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """The parsed TOML of `path`; a missing, binary, non-UTF-8 or malformed file is a `BadInputError`."""
    return _read_toml(path, what=what)
