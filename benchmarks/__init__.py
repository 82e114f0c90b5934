"""Benchmarks of the workbench: `python -m benchmarks.run [names...]` runs `bench_*.py` and writes RESULTS.md."""
