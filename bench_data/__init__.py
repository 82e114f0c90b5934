"""Bench runs of an EHSA: the `BenchRun` schema, readers, writers, validation and the virtual test bench."""
