"""The one reader of an engineer's TOML file, with one-line errors naming the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from bench_data.errors import BadInputError

#: Largest TOML file read (bytes): configuration files are a few kB; a larger one is not what was meant.
MAX_TOML_BYTES = 16 * 1024 * 1024


def read_toml(path: str | Path, *, what: str) -> dict[str, Any]:
    """The parsed TOML of `path` (`what` names the kind of file in the errors: "parameter", "scenario", ...).

    A missing file, a directory, a file larger than `MAX_TOML_BYTES`, a binary or non-UTF-8 file, malformed
    TOML, nesting too deep to parse and an unreadable file are each a `BadInputError` with one line naming
    `path`.
    """
    path = Path(path)
    if path.is_dir():
        raise BadInputError(path, f"is a directory, not a {what} file (TOML)")
    if not path.is_file():
        raise BadInputError(path, f"no such {what} file")
    try:
        size = path.stat().st_size
        if size > MAX_TOML_BYTES:
            raise BadInputError(path, f"{size} bytes is too large for a {what} file (at most {MAX_TOML_BYTES})")
        raw = path.read_bytes()
    except OSError as err:
        raise BadInputError(path, f"cannot read the {what} file: {err.strerror or err}") from None
    if b"\x00" in raw:
        raise BadInputError(path, f"is a binary file, not a {what} file (TOML text)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise BadInputError(path, f"not UTF-8 text (a {what} file is TOML)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise BadInputError(path, f"malformed TOML: {str(err).splitlines()[0]}") from None
    except RecursionError:
        raise BadInputError(path, "malformed TOML: nested too deeply") from None
