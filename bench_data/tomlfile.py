"""The one TOML reader and the one pydantic-error converter: every config file gives one-line errors.

Parameters, scenarios, campaign and fit configs, channel maps, requirements and document files all go through
`read_toml`, and their schema errors through `validation_message`, so a user sees the same words everywhere.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

from bench_data.errors import BadInputError

#: A TOML config larger than this is not a config (a data file given by mistake); refused before it is read.
MAX_TOML_BYTES = 16 * 2**20


def read_toml(path: str | Path, *, what: str) -> dict[str, Any]:
    """The parsed TOML of `path`; `what` names the kind of file in the error ("scenario", "channel map").

    A missing file, a directory, a binary or non-UTF-8 file, an oversized file or malformed TOML is a
    `BadInputError` naming the path, on one line (the TOML error keeps only its line number).
    """
    path = Path(path)
    if path.is_dir():
        raise BadInputError(str(path), f"is a directory, not a {what} file")
    try:
        if path.stat().st_size > MAX_TOML_BYTES:
            raise BadInputError(str(path), f"is larger than {MAX_TOML_BYTES // 2**20} MiB, not a {what} file")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise BadInputError(str(path), f"no such {what} file") from None
    except PermissionError:
        raise BadInputError(str(path), "cannot be read (permission denied)") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise BadInputError(str(path), f"not a text file ({what} files are UTF-8 TOML)") from None
    if "\x00" in text:
        raise BadInputError(str(path), f"not a text file ({what} files are UTF-8 TOML)")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        line = re.search(r"line (\d+)", str(err))
        raise BadInputError(str(path), f"not valid TOML{f' (line {line.group(1)})' if line else ''}") from None
    except RecursionError:
        raise BadInputError(str(path), "not valid TOML (nested too deeply)") from None


def error_location(loc: tuple[Any, ...] | list[Any]) -> str:
    """A pydantic location as a user writes it: ('segment', 1, 'amplitude') -> 'segment[1].amplitude'."""
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def validation_message(err: Any) -> str:
    """One line for the first error of a pydantic `ValidationError`: 'key segment[1].amplitud: unknown key'."""
    first = err.errors()[0]
    loc = error_location(first["loc"])
    msg = "unknown key" if first["type"] == "extra_forbidden" else first["msg"].removeprefix("Value error, ")
    return f"key {loc}: {msg}" if loc else msg
