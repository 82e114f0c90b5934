"""What a format reader hands to `bench_data.io`, and what every writer shares.

A reader (`bench_data.formats.<name>.read`) turns a file into a `RawFile`: groups of `RawSignal`s, a group per
time base. The helpers below serve every writer. This module imports nothing of `bench_data.io`, so the format
modules and `io` depend on it and not on each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench_data.channels import CHANNELS
from bench_data.errors import BadInputError
from bench_data.run import BenchRun

METADATA_LABEL = "run metadata"


@dataclass
class RawSignal:
    """One signal as stored in a file: its name there, its values (any dtype), and its unit if the file says."""

    name: str
    values: Any
    unit: str | None = None


@dataclass
class RawGroup:
    """Signals sharing one time base. `name` is "" for files without groups."""

    name: str
    signals: list[RawSignal] = field(default_factory=list)


@dataclass
class RawFile:
    """What a reader found: groups of signals, file attributes and (for files we wrote) the exact metadata."""

    groups: list[RawGroup]
    attrs: dict[str, Any] = field(default_factory=dict)  # rig attributes: metadata fields, the rest to `extra`
    stored_metadata: dict[str, Any] | None = None  # RunMetadata.to_dict() as written by this package


def export_units(name: str, units: str) -> str:
    """The unit a writer uses for a channel: its SI unit or its engineering unit."""
    channel = CHANNELS[name]
    return channel.si_unit if units == "si" else channel.eng_unit


def export_values(run: BenchRun, name: str, units: str) -> np.ndarray:
    """A channel's values in the unit `export_units` gives."""
    if units == "si":
        return np.asarray(run[name])
    from bench_data.units import from_si

    return from_si(run[name], CHANNELS[name].eng_unit)


def metadata_json(run: BenchRun) -> str:
    """The run metadata as the JSON text every writer stores (`RunMetadata.to_dict`)."""
    import json

    try:
        return json.dumps(run.metadata.to_dict(), sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as err:
        raise BadInputError("run metadata: extra", f"cannot be stored as JSON ({err})") from None


def load_metadata_json(text: Any, where: str) -> dict[str, Any]:
    """The inverse of `metadata_json`; a readable error when it is damaged."""
    import json

    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    from bench_data.limits import check_nesting

    try:
        value = json.loads(text)
    except (TypeError, ValueError):
        raise BadInputError(f"{where}: {METADATA_LABEL}", "is not valid JSON") from None
    except RecursionError:
        raise BadInputError(f"{where}: {METADATA_LABEL}", "is nested too deeply to read") from None
    if not isinstance(value, dict):
        raise BadInputError(f"{where}: {METADATA_LABEL}", "is not a JSON object")
    check_nesting(value, f"{where}: {METADATA_LABEL}")
    return value
