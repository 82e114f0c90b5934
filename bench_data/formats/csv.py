"""CSV: a header row `name [unit],...`, one row per sample, `,` (or `;`, tab) separated.

Comment lines (`#`) above the header carry the metadata: `# bench_data.metadata: {JSON}` as this package writes
it, or a TOML block (`# serial_number = "SN-1"`, `# supply_fraction = 0.9`) as a rig or a person writes it;
free-text comments are ignored. Units may instead come from a TOML sidecar (`run.toml`, see `channel_map`).
Values are written with Python's shortest round-trip repr, so SI values come back bit-exact.
"""

from __future__ import annotations

import io
import re
import tomllib
from pathlib import Path

import numpy as np

from bench_data import raw
from bench_data.errors import BadInputError
from bench_data.limits import check_nesting
from bench_data.run import METADATA_KEY, BenchRun

_STORED = f"# {METADATA_KEY}:"


def read(path: Path, where: str) -> raw.RawFile:
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        raise BadInputError(where, "not a readable CSV file (not UTF-8 text)") from None
    lines = text.splitlines()
    comments, header_at = [], None
    for i, line in enumerate(lines):
        if line.startswith("#"):
            comments.append(line)
        elif line.strip():
            header_at = i
            break
    if header_at is None:
        raise BadInputError(where, "no header row")
    delimiter = _delimiter(lines[header_at])
    names = [name.strip().strip('"') for name in lines[header_at].split(delimiter)]
    if any(not name for name in names):
        raise BadInputError(where, f"column {names.index('') + 1} of the header has no name")
    data = _values(lines[header_at + 1 :], delimiter, len(names), header_at + 2, where)
    signals = [raw.RawSignal(name, data[:, j]) for j, name in enumerate(names)]
    stored, attrs = _metadata(comments, where)
    return raw.RawFile([raw.RawGroup("", signals)], attrs=attrs, stored_metadata=stored)


def _delimiter(header: str) -> str:
    for candidate in (",", ";", "\t"):
        if candidate in header:
            return candidate
    return ","


def _values(lines: list[str], delimiter: str, width: int, first_line: int, where: str) -> np.ndarray:
    rows = [line for line in lines if line.strip() and not line.startswith("#")]
    if not rows:
        raise BadInputError(where, "no samples")
    for k, line in enumerate(lines):
        if line.strip() and not line.startswith("#") and line.count(delimiter) != width - 1:
            n = line.count(delimiter) + 1
            raise BadInputError(f"{where}: line {first_line + k}", f"has {n} values, the header has {width}")
    try:
        data = np.loadtxt(io.StringIO("\n".join(rows)), delimiter=delimiter, dtype=np.float64, ndmin=2)
    except ValueError as err:
        raise _value_error(err, lines, rows, first_line, where) from None
    return data


def _value_error(err: ValueError, lines: list[str], rows: list[str], first_line: int, where: str) -> BadInputError:
    match = re.search(r"could not convert string '(.*?)' to float64 at row (\d+), column (\d+)", str(err))
    if not match:
        return BadInputError(where, "not a readable CSV file (malformed rows)")
    text, row, column = match[1], int(match[2]), int(match[3])
    line = first_line + lines.index(rows[row])
    what = "is empty" if text.strip() == "" else f"{text!r} is not a number"
    return BadInputError(f"{where}: line {line}, column {column}", what)


def _metadata(comments: list[str], where: str) -> tuple[dict | None, dict]:
    for line in comments:
        if line.startswith(_STORED):
            return raw.load_metadata_json(line[len(_STORED) :], where), {}
    block = "\n".join(line[1:].strip() for line in comments)
    try:
        attrs = tomllib.loads(block)
    except tomllib.TOMLDecodeError:
        attrs = {}  # free-text comments, not a metadata block
    except RecursionError:
        raise BadInputError(f"{where}: metadata comments", "are nested too deeply to read") from None
    check_nesting(attrs, f"{where}: metadata comments")
    return None, attrs


def write(run: BenchRun, path: Path, units: str) -> None:
    header = ",".join(f"{name} [{raw.export_units(name, units)}]" for name in run.names)
    columns = [[repr(x) for x in raw.export_values(run, name, units).tolist()] for name in run.names]
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(f"{_STORED} {raw.metadata_json(run)}\n{header}\n")
        fh.writelines(",".join(row) + "\n" for row in zip(*columns, strict=True))
