"""The `BenchRun` schema: the channels of one bench run in SI units on one time base, plus its metadata.

A `BenchRun` is what every reader returns and every writer takes; the virtual bench produces the same object, so a
simulated and a measured run are interchangeable downstream. Channel names come from `bench_data.channels`
(`CHANNELS`), values are float64 in the channel's SI unit, and `time` is one of the channels.

Required channels (checked by `bench_data.validation.validate_run`): `REQUIRED_CHANNELS` below.
"""

from __future__ import annotations

import dataclasses
import math
import types
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench_data.errors import BadInputError

#: Channels every run must have: the time base, the command and the response of the position loop.
REQUIRED_CHANNELS: tuple[str, ...] = ("time", "position_command", "rod_position")

#: Key of the run metadata (JSON) in the files this package writes (Parquet schema, MAT variable, TDMS property).
METADATA_KEY = "bench_data.metadata"


@dataclass(frozen=True, eq=False)
class RunMetadata:
    """What is known about one bench run besides its signals. All numbers in SI units.

    `source_file`/`source_sha256` name the rig file the data came from: a reader fills them with the file it read
    unless the file already carries them (a converted run keeps the provenance of its original rig file).
    `extra` holds anything else (JSON-serialisable values), e.g. `stroke` (m, full stroke) used by validation.
    """

    part_number: str = ""
    serial_number: str = ""
    test_id: str = ""
    date: str = ""  # ISO 8601
    nominal_supply_pressure: float = 345e5  # Pa: 5000 psi aircraft hydraulics (seed, section 2)
    supply_fraction: float = 1.0  # of nominal; the seed's bench ran at 0.85-1.00
    load_fraction: float = 0.0  # of stall load: 0, 0.3, 0.6 on the seed's bench
    leakage_setting: float = 0.0  # m^3/s through the bench's by-pass restrictor
    oil_temperature: float = float("nan")  # K, mean over the run
    sample_rate: float = float("nan")  # Hz, as declared by the rig (or set by resampling)
    stimulus: str = ""
    source_file: str = ""
    source_sha256: str = ""
    resampled: bool = False  # True when channels were interpolated onto a new time base on reading
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # A read-only view keeps the frozen dataclass immutable all the way down.
        object.__setattr__(self, "extra", types.MappingProxyType(dict(self.extra)))

    @property
    def supply_pressure(self) -> float:
        """Supply pressure of the run, Pa."""
        return self.nominal_supply_pressure * self.supply_fraction

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict: NaN as None, infinities as "inf"/"-inf" (strict JSON has neither)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "extra":
                value = dict(value)
            elif isinstance(value, float) and math.isnan(value):
                value = None
            elif isinstance(value, float) and math.isinf(value):
                value = "inf" if value > 0 else "-inf"
            out[f.name] = value
        return out

    def replace(self, **changes: Any) -> RunMetadata:
        return dataclasses.replace(self, **changes)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, RunMetadata):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]  # mutable-looking content (extra); not hashable


#: Names of the metadata fields, by kind (readers use them to type-check values from files).
METADATA_STR_FIELDS = (
    "part_number", "serial_number", "test_id", "date", "stimulus", "source_file", "source_sha256",
)
METADATA_FLOAT_FIELDS = (
    "nominal_supply_pressure", "supply_fraction", "load_fraction", "leakage_setting", "oil_temperature",
    "sample_rate",
)


def _freeze(name: str, values: Any) -> np.ndarray:
    try:
        arr = np.array(values, dtype=np.float64, copy=True)
    except (TypeError, ValueError):
        raise BadInputError(f"channel {name}", "values are not numbers") from None
    if arr.ndim > 1 and arr.size == max(arr.shape):  # a MATLAB-style row or column vector
        arr = arr.reshape(-1)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class BenchRun:
    """The channels of one bench run (SI units, float64, one time base) and its metadata.

    `channels` maps vocabulary names (`bench_data.channels.CHANNELS`) to 1-D arrays of equal length, "time"
    included. Arrays are copied and made read-only on construction.
    """

    channels: Mapping[str, np.ndarray]
    metadata: RunMetadata = field(default_factory=RunMetadata)
    #: What the reader had to assume (a metadata field the file did not carry, given its default); shown by
    #: `inspect` and recorded in result folders, never written into bench files.
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        frozen = {str(name): _freeze(str(name), values) for name, values in self.channels.items()}
        object.__setattr__(self, "channels", types.MappingProxyType(frozen))

    @property
    def names(self) -> list[str]:
        """Channel names in stored order."""
        return list(self.channels)

    def has(self, name: str) -> bool:
        return name in self.channels

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(f"run has no channel {name!r} (has: {', '.join(self.channels)})") from None

    def __contains__(self, name: object) -> bool:
        return name in self.channels

    def __len__(self) -> int:
        """Number of samples."""
        return len(self.channels["time"]) if "time" in self.channels else 0

    @property
    def time(self) -> np.ndarray:
        """Sample times, s."""
        return self["time"]

    @property
    def duration(self) -> float:
        """Last minus first sample time, s (0 for fewer than two samples)."""
        t = self.time
        return float(t[-1] - t[0]) if len(t) > 1 else 0.0

    @property
    def sample_rate(self) -> float:
        """Declared sample rate (metadata) if given, else 1 / median time step, Hz (NaN below two samples)."""
        if math.isfinite(self.metadata.sample_rate):
            return self.metadata.sample_rate
        return measured_sample_rate(self.time)

    def replace(self, channels: Mapping[str, Any] | None = None, **metadata_changes: Any) -> BenchRun:
        """A copy with other channels and/or changed metadata fields (`run.replace(supply_fraction=0.9)`)."""
        metadata = self.metadata.replace(**metadata_changes) if metadata_changes else self.metadata
        return BenchRun(self.channels if channels is None else channels, metadata, self.warnings)

    def select(self, names: list[str] | tuple[str, ...]) -> BenchRun:
        """A copy with only the named channels (in that order)."""
        return self.replace({name: self[name] for name in names})

    def __eq__(self, other: object) -> bool:
        """Same channels (in any order) with identical values (NaN equal to NaN), and equal metadata."""
        if not isinstance(other, BenchRun):
            return NotImplemented
        return (
            set(self.channels) == set(other.channels)
            and all(np.array_equal(a, other.channels[n], equal_nan=True) for n, a in self.channels.items())
            and self.metadata == other.metadata
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"BenchRun({len(self)} samples, {self.duration:g} s, channels=[{', '.join(self.channels)}], "
            f"test_id={self.metadata.test_id!r})"
        )


def measured_sample_rate(time: np.ndarray) -> float:
    """1 / median time step, Hz; NaN when there are fewer than two samples or the median step is not positive."""
    if len(time) < 2:
        return float("nan")
    step = float(np.median(np.diff(time)))
    return 1.0 / step if step > 0 else float("nan")


#: SI unit of each numeric metadata field (a value given as text with a unit, "345 bar", is converted to it).
METADATA_SI_UNITS = {
    "nominal_supply_pressure": "Pa", "supply_fraction": "1", "load_fraction": "1", "leakage_setting": "m^3/s",
    "oil_temperature": "K", "sample_rate": "Hz",
}


def parse_metadata(values: Mapping[str, Any], where: str, unknown: str = "error") -> dict[str, Any]:
    """Typed `RunMetadata` fields from a mapping read from a file (TOML table, JSON, HDF5/TDMS attributes).

    Numbers are SI; a string with a unit ("345 bar", "40 degC", "90 %") is converted. `unknown` says what
    happens to keys that are not fields: "error" (typos in hand-written files), "extra" (rig attributes kept
    in `extra`) or "ignore".
    """
    from datetime import date, datetime

    names = {f.name for f in dataclasses.fields(RunMetadata)}
    out: dict[str, Any] = {}
    extra: dict[str, Any] = {}
    for key, value in values.items():
        here = f"{where}: metadata key {key}"
        if key not in names:
            if unknown == "error":
                raise BadInputError(f"{where}: metadata key {key}", "not a metadata field")
            if unknown == "extra":
                extra[str(key)] = _plain(value)
            continue
        if key in METADATA_STR_FIELDS:
            if isinstance(value, (date, datetime)):
                value = value.isoformat()
            if not isinstance(value, str):
                raise BadInputError(here, f"expected text, got {value!r}")
            if key == "date" and value:
                try:
                    datetime.fromisoformat(value)
                except ValueError:
                    raise BadInputError(here, f"{value!r} is not an ISO 8601 date") from None
            out[key] = value
        elif key in METADATA_FLOAT_FIELDS:
            out[key] = _metadata_number(value, METADATA_SI_UNITS[key], here)
        elif key == "resampled":
            if not isinstance(value, (bool, np.bool_)):
                raise BadInputError(here, f"expected true or false, got {value!r}")
            out[key] = bool(value)
        elif key == "extra":
            if not isinstance(value, Mapping):
                raise BadInputError(here, f"expected a table, got {value!r}")
            extra.update({str(k): _plain(v) for k, v in value.items()})
    if extra:
        out["extra"] = extra
    return out


def _metadata_number(value: Any, si_unit: str, where: str) -> float:
    from bench_data.units import parse_quantity

    if value is None:
        return float("nan")
    if isinstance(value, (bool, np.bool_)):
        raise BadInputError(where, f"expected a number, got {value!r}")
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    if isinstance(value, str):
        return parse_quantity(value, si_unit, where)
    raise BadInputError(where, f"expected a number, got {value!r}")


def _plain(value: Any) -> Any:
    """A file attribute as a JSON-serialisable value (NumPy scalars and arrays become Python ones)."""
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)
