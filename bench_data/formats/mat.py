"""MATLAB MAT files: v5 (scipy.io) and v7.3 (an HDF5 file, read and written with h5py), told apart by content.

Layout: a numeric vector per channel; a struct `units` with the unit of each (`units.p1 = 'bar'`); a struct per
extra time base (`slow.time`, `slow.oil_temperature`, `slow.units`) for multi-rate rigs; metadata as a struct
`metadata` of `RunMetadata` fields, or (as this package writes it) the exact JSON in the char variable
`bench_metadata`. Other scalar or text variables go to `metadata.extra`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bench_data import raw
from bench_data.errors import BadInputError
from bench_data.run import BenchRun

STORED = "bench_metadata"
_HEADER = 128  # bytes of the MAT header (text, subsystem offset, version, endianness)


def read(path: Path, where: str) -> raw.RawFile:
    import h5py

    with open(path, "rb") as fh:
        head = fh.read(_HEADER)
    if h5py.is_hdf5(str(path)):
        variables = _read_v73(path, where)
    elif head.startswith(b"MATLAB 5.0 MAT-file") or len(head) == _HEADER:
        variables = _read_v5(path, where)
    else:
        raise BadInputError(where, "not a readable MAT file (truncated or corrupt)")
    return _layout(variables, where)


def _read_v5(path: Path, where: str) -> dict[str, Any]:
    import scipy.io

    try:
        data = scipy.io.loadmat(str(path), simplify_cells=True, chars_as_strings=True)
    except NotImplementedError:
        raise BadInputError(where, "MAT v7.3 file without an HDF5 body (truncated or corrupt)") from None
    except Exception:  # scipy raises ValueError, TypeError, OSError, zlib.error, ... for damaged files
        raise BadInputError(where, "not a readable MAT file (truncated or corrupt)") from None
    return {k: v for k, v in data.items() if not k.startswith("__")}


def _read_v73(path: Path, where: str) -> dict[str, Any]:
    import h5py

    try:
        with h5py.File(path, "r") as fh:
            return {k: _h5_value(fh[k]) for k in fh if not k.startswith("#")}
    except (OSError, KeyError, RuntimeError, ValueError):
        raise BadInputError(where, "not a readable MAT file (truncated or corrupt)") from None


def _h5_value(obj) -> Any:
    import h5py

    cls = obj.attrs.get("MATLAB_class", b"")
    cls = cls.decode() if isinstance(cls, bytes) else str(cls)
    if isinstance(obj, h5py.Group):
        return {k: _h5_value(obj[k]) for k in obj if not k.startswith("#")}
    if obj.attrs.get("MATLAB_empty", 0):
        return "" if cls == "char" else np.zeros(0)
    data = obj[()]
    if cls == "char":
        return "".join(map(chr, np.asarray(data).T.reshape(-1)))
    if cls == "logical":
        return np.asarray(data, dtype=bool).T
    return np.asarray(data).T  # MATLAB is column-major: HDF5 holds the transpose


def _layout(variables: dict[str, Any], where: str) -> raw.RawFile:
    units = variables.pop("units", {})
    stored = variables.pop(STORED, None)
    metadata = variables.pop("metadata", None)
    flat = raw.RawGroup("")
    groups = [flat]
    attrs: dict[str, Any] = dict(metadata) if isinstance(metadata, dict) else {}
    for name, value in variables.items():
        if isinstance(value, dict):
            groups.append(_struct_group(name, value))
        elif _is_vector(value):
            flat.signals.append(raw.RawSignal(name, value, _unit(units, name)))
        else:
            attrs[name] = value.item() if isinstance(value, np.ndarray) and value.size == 1 else value
    if stored is not None and not isinstance(stored, str):
        raise BadInputError(f"{where}: {STORED}", "must be text (JSON)")
    return raw.RawFile(
        [g for g in groups if g.signals], attrs=attrs,
        stored_metadata=raw.load_metadata_json(stored, where) if stored is not None else None,
    )


def _is_vector(value: Any) -> bool:
    return isinstance(value, np.ndarray) and value.ndim >= 1 and value.size >= 1 and value.dtype.kind != "U"


def _struct_group(name: str, struct: dict[str, Any]) -> raw.RawGroup:
    units = struct.get("units", {})
    return raw.RawGroup(name, [raw.RawSignal(k, v, _unit(units, k)) for k, v in struct.items() if k != "units"])


def _unit(units: Any, name: str) -> str | None:
    value = units.get(name) if isinstance(units, dict) else None
    return value if isinstance(value, str) else None


def write(run: BenchRun, path: Path, units: str, version: str = "5") -> None:
    variables: dict[str, Any] = {name: raw.export_values(run, name, units) for name in run.names}
    variables["units"] = {name: raw.export_units(name, units) for name in run.names}
    variables[STORED] = raw.metadata_json(run)
    if version == "5":
        import scipy.io

        scipy.io.savemat(str(path), variables, do_compression=True, oned_as="column")
        _fix_v5_header(path)
    else:
        _write_v73(path, variables)


def _fix_v5_header(path: Path) -> None:
    """Replace scipy's header text (it holds the creation time) so the same run gives the same bytes."""
    with open(path, "r+b") as fh:
        fh.write(b"MATLAB 5.0 MAT-file, Platform: posix, Created by: bench_data".ljust(116, b" "))


def _write_v73(path: Path, variables: dict[str, Any]) -> None:
    """A MAT v7.3 file: HDF5 with a 512-byte MATLAB user block and MATLAB_class attributes."""
    import h5py

    with h5py.File(path, "w", userblock_size=512) as fh:
        for name, value in variables.items():
            _h5_write(fh, name, value)
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created by: bench_data HDF5 schema 1.00 ."
    with open(path, "r+b") as fh:
        fh.write(header.ljust(116, b" ") + b" " * 8 + b"\x00\x02" + b"IM")


def _h5_write(parent, name: str, value: Any) -> None:
    import h5py

    if isinstance(value, dict):
        group = parent.create_group(name)
        group.attrs["MATLAB_class"] = np.bytes_("struct")
        vlen = h5py.vlen_dtype(np.dtype("S1"))
        fields = np.empty(len(value), dtype=vlen)
        for i, key in enumerate(value):
            fields[i] = np.frombuffer(key.encode(), dtype="S1")
        group.attrs.create("MATLAB_fields", fields, dtype=vlen)
        for key, item in value.items():
            _h5_write(group, key, item)
    elif isinstance(value, str):
        codes = np.array([[ord(c)] for c in value], dtype=np.uint16)  # a 1-by-n char row, transposed
        ds = parent.create_dataset(name, data=codes)
        ds.attrs["MATLAB_class"] = np.bytes_("char")
        ds.attrs["MATLAB_int_decode"] = np.int32(2)
    else:
        ds = parent.create_dataset(name, data=np.asarray(value, dtype=np.float64).reshape(1, -1))
        ds.attrs["MATLAB_class"] = np.bytes_("double")
