"""Reading and writing bench runs: `read_run(path)` and `write_run(run, path)`, the format chosen by the suffix.

- `.parquet`, `.pq`: Parquet, the canonical format: a column per channel, unit in the field metadata, run
  metadata in the schema;
- `.csv`: CSV, header `name [unit]`, metadata as a `#`-commented block above it, or a TOML sidecar;
- `.mat`: MATLAB v5 (scipy) or v7.3 (HDF5, by h5py): a vector per channel, a `units` struct, the metadata;
- `.h5`, `.hdf5`, `.hdf`: HDF5, a dataset per channel with a `unit` attribute, a group per time base;
- `.tdms`: NI TDMS (npTDMS), a group per time base, `unit_string` property, waveform or explicit time;
- `.mf4`, `.mdf`: ASAM MDF4 (asammdf, the optional `mdf` extra).

All are read and written (the issue asks writers for Parquet, CSV and MAT; the other three are written too, for
exchange, for the sample files and for round-trip tests).

Every reader turns the file into groups of raw signals (a group per time base); `assemble` then applies the
channel map, converts units to SI, checks types and lengths, merges (or, only when asked, resamples) the time
bases and builds the `BenchRun`. Every problem is a `BadInputError` naming the file and the channel or key.

Writers write SI values by default (`units="si"`: values come back bit-exact); `units="eng"` writes bar, mm,
mA, degC, ... for people (`read_run` converts them back, exact to rounding). Writes are atomic: a temporary name
in the same folder, then a rename; on any error the temporary file is removed and nothing is left behind.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench_data.atomic import atomic_path
from bench_data.channel_map import ChannelMap, MapEntry, load_channel_map, sidecar_path
from bench_data.channels import CHANNELS
from bench_data.errors import BadInputError
from bench_data.formats import FORMATS, format_module
from bench_data.limits import check_samples
from bench_data.raw import METADATA_LABEL, RawFile, RawGroup, RawSignal
from bench_data.run import BenchRun, RunMetadata, measured_sample_rate, parse_metadata


def file_format(path: str | Path) -> str:
    """The format of a path from its suffix; `BadInputError` for an unknown one."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        known = ", ".join(sorted(set(FORMATS)))
        raise BadInputError(str(path), f"unknown file type {suffix or '(no suffix)'!r} (known: {known})")
    return FORMATS[suffix]


def read_run(
    path: str | Path,
    channel_map: ChannelMap | str | Path | None = None,
    resample: float | None = None,
    validate: bool = True,
) -> BenchRun:
    """Read one bench run from a file, SI inside, validated (`validate_run`) unless `validate=False`.

    `channel_map`: a `ChannelMap`, the path of a channel-map TOML, or None (then a TOML sidecar next to the file,
    `run.toml` for `run.csv`, is used if present). `resample`: a rate in Hz to interpolate every channel onto one
    uniform time base (needed for multi-rate files; recorded in the metadata as `resampled` and `sample_rate`).
    """
    where = str(path)
    fmt = file_format(path)
    p = Path(path)
    if not p.exists():
        raise BadInputError(where, "no such file")
    if p.is_dir():
        raise BadInputError(where, "is a directory, not a bench file")
    if p.stat().st_size == 0:
        raise BadInputError(where, "empty file")
    if resample is not None and not (math.isfinite(resample) and resample > 0):
        raise BadInputError("resample", f"must be a positive rate in Hz, got {resample:g}")
    cmap = resolve_channel_map(path, channel_map)
    raw = format_module(fmt).read(p, where)
    run = assemble(raw, where, cmap, resample)
    from bench_data.checksums import sha256_file

    if not run.metadata.source_file:
        run = run.replace(source_file=p.name, source_sha256=sha256_file(p))
    if validate:
        from bench_data.validation import validate_run

        validate_run(run, where)
    return run


def resolve_channel_map(path: str | Path, channel_map: ChannelMap | str | Path | None) -> ChannelMap | None:
    if isinstance(channel_map, ChannelMap):
        return channel_map
    if channel_map is not None:
        return load_channel_map(channel_map)
    sidecar = sidecar_path(path)
    return load_channel_map(sidecar) if sidecar else None


def applied_channel_map(path: str | Path, channel_map: ChannelMap | str | Path | None) -> str:
    """Which channel map `read_run(path, channel_map)` applies, for the user: "" (none), "PATH (given)" or
    "PATH (sidecar)"."""
    if channel_map is not None:
        where = channel_map.path if isinstance(channel_map, ChannelMap) else str(channel_map)
        return f"{where} (given)"
    sidecar = sidecar_path(path)
    return f"{sidecar} (sidecar)" if sidecar else ""


_HEADER_UNIT = re.compile(r"^\s*(?P<name>.*?)\s*[\[(]\s*(?P<unit>[^\[\]()]*?)\s*[\])]\s*$")


def split_header(text: str) -> tuple[str, str | None]:
    """`"p1 [bar]"` -> `("p1", "bar")`; `"p1 (bar)"` likewise; `"p1"` -> `("p1", None)`."""
    match = _HEADER_UNIT.match(text)
    if match and match["name"]:
        return match["name"], match["unit"]
    return text.strip(), None


@dataclass
class _Channel:
    name: str  # vocabulary name
    values: np.ndarray  # SI
    origin: str  # where it came from in the file, for messages


def assemble(raw: RawFile, where: str, cmap: ChannelMap | None, resample: float | None) -> BenchRun:
    """Map, convert and merge a reader's groups into a `BenchRun` (see the module docstring)."""
    used: set[str] = set()
    bases: list[tuple[str, dict[str, _Channel]]] = []
    seen: dict[str, str] = {}
    for group in raw.groups:
        channels = _group_channels(group, where, cmap, used)
        if not channels:
            continue
        for name, ch in channels.items():
            if name in seen and name != "time":  # every time base has its own time
                raise BadInputError(f"{where}: channel {name}", f"appears twice ({seen[name]} and {ch.origin})")
            seen[name] = ch.origin
        bases.append((group.name, channels))
    if cmap is not None:
        missing = [source for source in cmap.entries if source not in used]
        if missing:
            raise BadInputError(
                f"{cmap.path}: [channels] {missing[0]}", f"no such channel in {where}"
            )
    if not bases:
        raise BadInputError(where, "no channels")
    channels, resampled_from = _one_time_base(bases, where, resample)
    metadata = _metadata(raw, where, cmap)
    if resample is not None:
        metadata = metadata.replace(
            resampled=True, sample_rate=float(resample), extra={**metadata.extra, "resampled_from": resampled_from}
        )
    order = {name: i for i, name in enumerate(CHANNELS)}  # canonical order, whatever the file's
    return BenchRun(dict(sorted(channels.items(), key=lambda item: order[item[0]])), metadata,
                    warnings=_defaulted(raw, cmap, where))


def _group_channels(group: RawGroup, where: str, cmap: ChannelMap | None, used: set[str]) -> dict[str, _Channel]:
    out: dict[str, _Channel] = {}
    for signal in group.signals:
        base, header_unit = split_header(signal.name)
        origin = f"{group.name}/{base}" if group.name else base
        entry = cmap.lookup(base, group.name) if cmap else None
        if entry is not None:
            used.add(entry.source)
        elif cmap is not None and cmap.unmapped == "ignore" and base not in CHANNELS:
            continue
        elif base not in CHANNELS:
            hint = "add it to the channel map" if cmap else "map it with a channel map (--channel-map)"
            raise BadInputError(f"{where}: channel {origin}", f"not a channel of the vocabulary; {hint}")
        entry = entry or MapEntry(base, base)
        if entry.name in out:
            raise BadInputError(
                f"{where}: channel {entry.name}", f"appears twice ({out[entry.name].origin} and {origin})"
            )
        out[entry.name] = _Channel(entry.name, _to_si(signal, header_unit, entry, where, origin), origin)
    if out and "time" not in out:
        label = f"group {group.name}" if group.name else "the file"
        raise BadInputError(where, f"{label} has no time channel")
    n = len(out["time"].values) if out else 0
    for ch in out.values():
        if len(ch.values) != n:
            raise BadInputError(f"{where}: channel {ch.origin}", f"has {len(ch.values)} samples, time has {n}")
    return out


def _to_si(signal: RawSignal, header_unit: str | None, entry: MapEntry, where: str, origin: str) -> np.ndarray:
    from bench_data.units import conversion, quantity_name

    here = f"{where}: channel {origin}"
    values = numeric_values(signal.values, here)
    file_unit = header_unit if header_unit is not None else signal.unit
    if header_unit is not None and signal.unit is not None and not _same_unit(header_unit, signal.unit, here):
        raise BadInputError(here, f"the name says {header_unit!r} but the unit attribute says {signal.unit!r}")
    calibrated = entry.scale != 1.0 or entry.offset != 0.0
    if calibrated:
        values = values * entry.scale + entry.offset
        unit = entry.unit
    else:
        unit = entry.unit if entry.unit is not None else file_unit
        if entry.unit is not None and file_unit is not None:
            _check_same_unit(entry.unit, file_unit, here)
    if unit is None or (unit.strip() == "" and CHANNELS[entry.name].si_unit != "1"):
        raise BadInputError(here, "no unit (give it in the file, e.g. 'p1 [bar]', in a sidecar or a channel map)")
    try:
        conv = conversion(unit)
    except BadInputError:
        raise BadInputError(here, f"unknown unit {unit!r}") from None
    expected = CHANNELS[entry.name].si_unit
    if conv.si_unit != expected:
        raise BadInputError(
            here,
            f"unit {unit!r} is a {conv.quantity}; {entry.name} needs a {quantity_name(expected)} ({expected})",
        )
    return conv.to_si(values)


def _check_same_unit(map_unit: str, file_unit: str, here: str) -> None:
    if not _same_unit(map_unit, file_unit, here):
        raise BadInputError(here, f"the channel map says {map_unit!r} but the file says {file_unit!r}")


def _same_unit(a: str, b: str, here: str) -> bool:
    """Whether two unit spellings mean the same conversion ("bar" and "bar", "degC" and "°C")."""
    from bench_data.units import conversion

    try:
        ca, cb = conversion(a), conversion(b)
    except BadInputError as err:
        raise BadInputError(here, f"unknown unit {err.where.removeprefix('unit ')}") from None
    return (ca.si_unit, ca.factor, ca.offset) == (cb.si_unit, cb.factor, cb.offset)


def numeric_values(values: Any, where: str) -> np.ndarray:
    """A 1-D float64 array from a reader's values; `BadInputError` for text, booleans, complex or 2-D data."""
    arr = np.asarray(values)
    if arr.ndim > 1 and arr.size == max(arr.shape):
        arr = arr.reshape(-1)
    if arr.ndim != 1:
        raise BadInputError(where, f"expected a 1-D signal, got shape {arr.shape}")
    kind = arr.dtype.kind
    if kind in "iuf":
        return arr.astype(np.float64)
    names = {"b": "booleans", "c": "complex numbers", "U": "text", "S": "text", "O": "text", "M": "dates"}
    raise BadInputError(where, f"values are {names.get(kind, arr.dtype.name)}, expected numbers")


def _one_time_base(
    bases: list[tuple[str, dict[str, _Channel]]], where: str, resample: float | None
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    times = [chs["time"].values for _, chs in bases]
    rates = {name or "file": float(f"{measured_sample_rate(chs['time'].values):.9g}") for name, chs in bases}
    same = all(len(t) == len(times[0]) and np.array_equal(t, times[0]) for t in times[1:])
    if resample is None:
        if not same:
            listing = ", ".join(f"{name} at {rate:.6g} Hz" for name, rate in rates.items())
            raise BadInputError(
                where, f"channels are on {len(bases)} time bases ({listing}); resample them (a rate in Hz)"
            )
        merged = {"time": times[0]}
        for _, chs in bases:
            merged.update({n: ch.values for n, ch in chs.items() if n != "time"})
        return merged, rates
    return _resample(bases, where, float(resample)), rates


def _resample(bases: list[tuple[str, dict[str, _Channel]]], where: str, rate: float) -> dict[str, np.ndarray]:
    """Linear interpolation of every channel onto `t0 + k / rate` over the span all time bases cover."""
    from bench_data.validation import time_problems

    for name, chs in bases:
        t = chs["time"].values
        here = f"{where}: channel {chs['time'].origin}"
        if not np.all(np.isfinite(t)):
            raise BadInputError(here, "time stamps are not all finite; cannot resample")
        for problem in time_problems(t, here):
            if "gap" not in problem.what:
                raise problem.error()
        if len(t) < 2:
            raise BadInputError(f"{where}: group {name or 'file'}", "needs at least 2 samples to resample")
    start = max(float(chs["time"].values[0]) for _, chs in bases)
    stop = min(float(chs["time"].values[-1]) for _, chs in bases)
    if stop <= start:
        raise BadInputError(where, "the time bases do not overlap; cannot resample")
    rows = 1 + sum(len(chs) for _, chs in bases)  # every channel interpolated onto the grid, 8 B a value
    n = check_samples(math.floor((stop - start) * rate * (1 + 1e-12)) + 1, 8 * rows, "resample", "samples")
    grid = start + np.arange(n) / rate
    out = {"time": grid}
    for _, chs in bases:
        t = chs["time"].values
        out.update({name: np.interp(grid, t, ch.values) for name, ch in chs.items() if name != "time"})
    return out


#: Metadata fields whose default changes what a run means (a supply pressure): a file without them gets a warning.
DEFAULTED_FIELDS = ("nominal_supply_pressure",)


def _defaulted(raw: RawFile, cmap: ChannelMap | None, where: str) -> tuple[str, ...]:
    given = set(raw.stored_metadata if raw.stored_metadata is not None else raw.attrs)
    given |= set(cmap.metadata) if cmap is not None else set()
    defaults = RunMetadata()
    return tuple(
        f"{where}: metadata field {name} missing; assumed {getattr(defaults, name) / 1e5:g} bar"
        for name in DEFAULTED_FIELDS if name not in given
    )


def _metadata(raw: RawFile, where: str, cmap: ChannelMap | None) -> RunMetadata:
    if raw.stored_metadata is not None:
        fields = parse_metadata(raw.stored_metadata, f"{where}: {METADATA_LABEL}", unknown="extra")
    else:
        fields = parse_metadata(raw.attrs, where, unknown="extra")
    if cmap is not None:
        fields.update(cmap.metadata)
    return RunMetadata(**fields)


# --- writing ---------------------------------------------------------------------------------------------------


def write_run(run: BenchRun, path: str | Path, units: str = "si", mat_version: str = "5") -> Path:
    """Write a run atomically, the format from the suffix (see the module docstring). Returns the path.

    `units`: "si" (exact round trip) or "eng" (the channels' engineering units). `mat_version`: "5" or "7.3".
    Refuses (`BadInputError`) a run whose structure is broken: unknown channels, missing time, unequal lengths.
    """
    from bench_data.validation import structure_problems

    where = str(path)
    fmt = file_format(path)
    if units not in ("si", "eng"):
        raise BadInputError("units", f"must be 'si' or 'eng', got {units!r}")
    if mat_version not in ("5", "7.3"):
        raise BadInputError("mat_version", f"must be '5' or '7.3', got {mat_version!r}")
    problems = structure_problems(run, where, required=("time",))
    if problems:
        raise problems[0].error()
    target = Path(path)
    if target.is_dir():
        raise BadInputError(where, "is a directory")
    if not target.parent.is_dir():
        raise BadInputError(where, f"folder {str(target.parent)!r} does not exist")
    module = format_module(fmt)
    with atomic_path(target) as tmp:
        if fmt == "mat":
            module.write(run, tmp, units, mat_version)
        else:
            module.write(run, tmp, units)
    return target
