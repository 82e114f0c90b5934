"""Appendix: every metadata key of every bench run (the bench-data section shows one compact table)."""

from __future__ import annotations

from reports.context import Context
from reports.model import Section
from reports.sections.bench import run_metadata_table

KIND = "run_metadata"
ORDER = 91


def build(ctx: Context) -> Section | None:
    runs = ctx.bench_runs()
    if not runs:
        return None
    return Section(KIND, "Bench-run metadata", tuple(run_metadata_table(run) for _, run in runs), part="appendix")
