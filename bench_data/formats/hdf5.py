"""HDF5 (h5py): a 1-D dataset per channel with its unit in a `unit` (or `units`) attribute; the datasets of one
group share that group's `time` dataset (a group per time base for multi-rate rigs). Root attributes that name
`RunMetadata` fields are metadata; others go to `metadata.extra`. This package writes the datasets at the root and
the exact metadata as JSON in the root attribute `bench_data.metadata`."""

from __future__ import annotations

from pathlib import Path

from bench_data import raw
from bench_data.errors import BadInputError
from bench_data.run import METADATA_KEY, BenchRun

_UNIT_KEYS = ("unit", "units", "Unit", "Units", "unit_string")


def read(path: Path, where: str) -> raw.RawFile:
    import h5py

    try:
        fh = h5py.File(path, "r")
    except (OSError, ValueError):
        raise BadInputError(where, "not a readable HDF5 file (truncated or corrupt)") from None
    try:
        with fh:
            return _read_open(fh, where)
    except (OSError, RuntimeError, KeyError):
        raise BadInputError(where, "not a readable HDF5 file (truncated or corrupt)") from None


def _read_open(fh, where: str) -> raw.RawFile:
    import h5py

    groups: dict[str, raw.RawGroup] = {}

    def visit(name: str, obj) -> None:
        if isinstance(obj, h5py.Dataset):
            parent = name.rpartition("/")[0]
            unit = next((_text(obj.attrs[k]) for k in _UNIT_KEYS if k in obj.attrs), None)
            values = obj[()]
            signal = raw.RawSignal(name.rpartition("/")[2], values, unit)
            groups.setdefault(parent, raw.RawGroup(parent)).signals.append(signal)

    fh.visititems(visit)
    attrs = {k: _attr(v) for k, v in fh.attrs.items() if k != METADATA_KEY}
    stored = fh.attrs.get(METADATA_KEY)
    metadata = raw.load_metadata_json(stored, where) if stored else None
    return raw.RawFile(list(groups.values()), attrs=attrs, stored_metadata=metadata)


def _text(value) -> str:
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)


def _attr(value):
    import numpy as np

    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray) and value.shape == ():
        return value.item()
    return value


def write(run: BenchRun, path: Path, units: str) -> None:
    import h5py

    with h5py.File(path, "w") as fh:
        fh.attrs[METADATA_KEY] = raw.metadata_json(run)
        for name in run.names:
            ds = fh.create_dataset(name, data=raw.export_values(run, name, units))
            ds.attrs["unit"] = raw.export_units(name, units)
