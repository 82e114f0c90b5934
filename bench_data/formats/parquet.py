"""Parquet, the canonical format at rest: a float64 column per channel with its unit in the field metadata
(`unit`), and the run metadata as JSON in the schema metadata (`bench_data.metadata`)."""

from __future__ import annotations

from pathlib import Path

from bench_data import raw
from bench_data.errors import BadInputError
from bench_data.run import METADATA_KEY, BenchRun


def read(path: Path, where: str) -> raw.RawFile:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError, ValueError):
        raise BadInputError(where, "not a readable Parquet file (truncated or corrupt)") from None
    signals = []
    for fld, column in zip(table.schema, table.columns, strict=True):
        if fld.name.startswith("__index_level_"):  # a pandas index written along with the columns
            continue
        unit = (fld.metadata or {}).get(b"unit")
        if pa.types.is_integer(fld.type) or pa.types.is_floating(fld.type):
            values = column.to_numpy()
        else:
            values = column.to_numpy(zero_copy_only=False)
        signals.append(raw.RawSignal(fld.name, values, unit.decode() if unit is not None else None))
    stored = (table.schema.metadata or {}).get(METADATA_KEY.encode())
    metadata = raw.load_metadata_json(stored, where) if stored else None
    return raw.RawFile([raw.RawGroup("", signals)], stored_metadata=metadata)


def write(run: BenchRun, path: Path, units: str) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    fields, arrays = [], []
    for name in run.names:
        unit = {"unit": raw.export_units(name, units)}
        fields.append(pa.field(name, pa.float64(), nullable=False, metadata=unit))
        arrays.append(pa.array(raw.export_values(run, name, units), type=pa.float64()))
    schema = pa.schema(fields, metadata={METADATA_KEY: raw.metadata_json(run)})
    pq.write_table(pa.Table.from_arrays(arrays, schema=schema), path, compression="zstd")
