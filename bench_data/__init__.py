"""Bench runs of an EHSA: the `BenchRun` schema, readers, writers, validation, units.

A leaf of the package graph: it imports nothing of `workbench`, `identification`, `phm` or `reports` (the
virtual test bench that simulates runs lives in `workbench.virtual_bench`).

Public API (imported lazily, so `import bench_data.errors` stays cheap for the CLI's start-up):

- `BenchRun`, `RunMetadata`, `REQUIRED_CHANNELS` (`bench_data.run`)
- `read_run(path, channel_map=None, resample=None)`, `write_run(run, path)` (`bench_data.io`)
- `validate_run(run, where=None, strict=True)` (`bench_data.validation`)
- `to_si(values, unit)`, `parse_quantity(text, si_unit, where)`, `convert(value, src, dst)` (`bench_data.units`),
  `load_channel_map(path)` (`bench_data.channel_map`), `read_toml(path, what=...)` (`bench_data.tomlfile`)
- `inspect_files(paths)`, `inspect_to_folder(paths, out)` (`bench_data.inspection`)
- `ResultFolder`, `check_output` (`bench_data.results`): the result folders every command writes
- `BadInputError`, `ComputationError` (`bench_data.errors`)
"""

from __future__ import annotations

from bench_data.lazy import lazy_getattr

_EXPORTS = {
    "BenchRun": "bench_data.run",
    "RunMetadata": "bench_data.run",
    "REQUIRED_CHANNELS": "bench_data.run",
    "read_run": "bench_data.io",
    "write_run": "bench_data.io",
    "validate_run": "bench_data.validation",
    "to_si": "bench_data.units",
    "load_channel_map": "bench_data.channel_map",
    "ChannelMap": "bench_data.channel_map",
    "inspect_files": "bench_data.inspection",
    "inspect_to_folder": "bench_data.inspection",
    "parse_quantity": "bench_data.units",
    "convert": "bench_data.units",
    "read_toml": "bench_data.tomlfile",
    "ResultFolder": "bench_data.results",
    "check_output": "bench_data.results",
    "BadInputError": "bench_data.errors",
    "ComputationError": "bench_data.errors",
}

__all__ = sorted(_EXPORTS)

__getattr__ = lazy_getattr(__name__, _EXPORTS)
