"""Reading an engineer's TOML file (requirements, document data) with one-line errors naming the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from bench_data.errors import BadInputError


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """The parsed TOML of `path`; a missing, non-UTF-8 or malformed file is a `BadInputError`."""
    if not path.is_file():
        raise BadInputError(path, f"no such {what} file")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise BadInputError(path, "not UTF-8 text") from None
    except tomllib.TOMLDecodeError as err:
        raise BadInputError(path, f"malformed TOML: {err}") from None
