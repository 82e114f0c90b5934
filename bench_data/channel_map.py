"""Channel maps: a rig's own channel names and units mapped onto the channel vocabulary (TOML).

```toml
# rig_a.toml
[channels]
"Time" = "time"                                         # short form: vocabulary name, unit from the file
"LVDT_ROD" = { name = "rod_position", unit = "mm" }
"P_A" = { name = "p1", unit = "bar" }
"PT_SUP" = { name = "supply_pressure", unit = "V", scale = 50.0 }   # 0-10 V -> 0-500 bar: unit of scale*raw
"fast/CMD" = { name = "position_command", unit = "mm" }  # group/channel for files with groups (HDF5, TDMS)
"p2" = { unit = "bar" }                                 # name defaults to the key (a CSV sidecar does this)

[metadata]                                              # RunMetadata fields; numbers SI or text with a unit
serial_number = "SN-0042"
supply_fraction = 0.9
nominal_supply_pressure = "345 bar"

[options]
unmapped = "error"                                      # or "ignore": drop file channels the map does not name
```

With `scale`/`offset` the value in `unit` is `scale * raw + offset` (sensor calibration of raw volts or counts);
`unit` then names the unit of the result. A CSV file `run.csv` with a `run.toml` next to it uses that file as its
map (a "sidecar") unless another map is given.
"""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench_data.channels import CHANNELS
from bench_data.errors import BadInputError
from bench_data.tomlfile import read_toml


@dataclass(frozen=True)
class MapEntry:
    """One rig channel: its vocabulary name, the unit of its (scaled) values, and an optional calibration."""

    source: str
    name: str
    unit: str | None = None
    scale: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class ChannelMap:
    entries: Mapping[str, MapEntry] = field(default_factory=dict)
    metadata: Mapping[str, Any] = field(default_factory=dict)
    unmapped: str = "error"
    path: str = ""

    def lookup(self, name: str, group: str = "") -> MapEntry | None:
        """The entry for a file channel, by `group/name` first, then by `name`."""
        if group and f"{group}/{name}" in self.entries:
            return self.entries[f"{group}/{name}"]
        return self.entries.get(name)


_TOP_KEYS = {"channels", "metadata", "options"}
_ENTRY_KEYS = {"name", "unit", "scale", "offset"}


def load_channel_map(path: str | Path) -> ChannelMap:
    """Read and check a channel-map TOML file; every problem is a `BadInputError` naming the file and key."""
    return channel_map_from_dict(read_toml(path, what="channel map"), str(path))


def channel_map_from_dict(doc: Mapping[str, Any], where: str = "channel map") -> ChannelMap:
    for key in doc:
        if key not in _TOP_KEYS:
            raise BadInputError(f"{where}: [{key}]", f"unknown section (known: {', '.join(sorted(_TOP_KEYS))})")
    channels = doc.get("channels", {})
    if not isinstance(channels, Mapping):
        raise BadInputError(f"{where}: channels", "must be a table")
    entries: dict[str, MapEntry] = {}
    targets: dict[str, str] = {}
    for source, spec in channels.items():
        entry = _entry(source, spec, where)
        if entry.name in targets:
            raise BadInputError(
                f"{where}: [channels] {source}", f"maps to {entry.name}, already mapped from {targets[entry.name]}"
            )
        targets[entry.name] = source
        entries[source] = entry
    metadata = doc.get("metadata", {})
    if not isinstance(metadata, Mapping):
        raise BadInputError(f"{where}: metadata", "must be a table")
    from bench_data.run import parse_metadata

    parsed = parse_metadata(metadata, where, unknown="error")
    options = doc.get("options", {})
    if not isinstance(options, Mapping):
        raise BadInputError(f"{where}: options", "must be a table")
    for key in options:
        if key != "unmapped":
            raise BadInputError(f"{where}: [options] {key}", "unknown option (known: unmapped)")
    unmapped = options.get("unmapped", "error")
    if unmapped not in ("error", "ignore"):
        raise BadInputError(f"{where}: [options] unmapped", f"must be \"error\" or \"ignore\", got {unmapped!r}")
    return ChannelMap(types.MappingProxyType(entries), types.MappingProxyType(parsed), unmapped, where)


def _entry(source: str, spec: Any, where: str) -> MapEntry:
    here = f"{where}: [channels] {source}"
    if isinstance(spec, str):
        spec = {"name": spec}
    if not isinstance(spec, Mapping):
        raise BadInputError(here, "must be a vocabulary name or a table {name, unit, scale, offset}")
    for key in spec:
        if key not in _ENTRY_KEYS:
            raise BadInputError(here, f"unknown key {key!r} (known: {', '.join(sorted(_ENTRY_KEYS))})")
    name = spec.get("name", source)
    if name not in CHANNELS:
        raise BadInputError(here, f"{name!r} is not a channel of the vocabulary")
    unit = spec.get("unit")
    if unit is not None and not isinstance(unit, str):
        raise BadInputError(here, f"unit must be text, got {unit!r}")
    numbers = {}
    for key, default in (("scale", 1.0), ("offset", 0.0)):
        value = spec.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise BadInputError(here, f"{key} must be a number, got {value!r}")
        numbers[key] = float(value)
    return MapEntry(source, name, unit, numbers["scale"], numbers["offset"])


def sidecar_path(path: str | Path) -> Path | None:
    """The TOML sidecar of a data file (`run.csv` -> `run.toml`), if it exists."""
    candidate = Path(path).with_suffix(".toml")
    return candidate if candidate.is_file() and candidate != Path(path) else None
