"""One module per file format: `read(path, where) -> RawFile` and `write(run, path, units)`.

`FORMATS` maps a file suffix to its format's name and `format_module(name)` gives the module: the one registry
of readers and writers. The modules import only `bench_data.raw` (never `bench_data.io`), so the registry names
them statically; they are imported on first use to keep `import bench_data` cheap.
"""

from __future__ import annotations

from types import ModuleType

FORMATS = {
    ".parquet": "parquet", ".pq": "parquet", ".csv": "csv", ".mat": "mat", ".h5": "hdf5", ".hdf5": "hdf5",
    ".hdf": "hdf5", ".tdms": "tdms", ".mf4": "mdf", ".mdf": "mdf",
}


def format_module(name: str) -> ModuleType:
    """The reader/writer module of a format named in `FORMATS`."""
    if name == "parquet":
        from bench_data.formats import parquet as module
    elif name == "csv":
        from bench_data.formats import csv as module
    elif name == "mat":
        from bench_data.formats import mat as module
    elif name == "hdf5":
        from bench_data.formats import hdf5 as module
    elif name == "tdms":
        from bench_data.formats import tdms as module
    elif name == "mdf":
        from bench_data.formats import mdf as module
    else:
        raise KeyError(name)
    return module
