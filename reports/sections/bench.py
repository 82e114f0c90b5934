"""Bench data: for every run of every `bench-inspect` folder, its metadata, channels and validation verdict."""

from __future__ import annotations

from typing import Any

from reports.context import Context
from reports.folders import Folder
from reports.model import MISSING, Block, Heading, Paragraph, Section, Table
from reports.sections._common import flatten, run_id
from reports.units import fmt, fmt_percent, fmt_si

KIND = "bench"
ORDER = 50
FOLDER_KINDS = ("bench-inspect",)

#: metadata key -> SI unit, for display in engineering units (fractions are shown as percentages).
_METADATA_UNITS = {
    "nominal_supply_pressure": "Pa", "leakage_setting": "m^3/s", "oil_temperature": "K", "sample_rate": "Hz",
}
_FRACTIONS = ("supply_fraction", "load_fraction")


def _metadata_value(key: str, value: Any) -> str:
    if key in _METADATA_UNITS:
        return fmt_si(value, _METADATA_UNITS[key])
    if key in _FRACTIONS:
        return fmt_percent(value)
    return value if isinstance(value, str) and value else fmt(value)


def _verdict(run: dict[str, Any]) -> str:
    valid = run.get("valid")
    return MISSING if valid is None else ("PASS" if valid else "FAIL")


def _overview(runs: list[tuple[Folder, dict[str, Any]]]) -> Table:
    rows = []
    for _, run in runs:
        md = run.get("metadata") or {}
        rows.append((run_id(run), str(run.get("file") or MISSING), fmt_percent(md.get("supply_fraction")),
                     fmt_percent(md.get("load_fraction")), fmt_si(md.get("leakage_setting"), "m^3/s", 3),
                     fmt_si(run.get("duration"), "s", 3), str(len(run.get("channels") or [])), _verdict(run)))
    return Table("Bench runs inspected",
                 ("Run", "File", "Supply", "Load", "Leakage", "Duration", "Channels", "Validation"),
                 tuple(rows), widths=(1, 2.4, 0.7, 0.6, 0.9, 0.7, 0.7, 0.8), mono=(1,), verdict_column=7,
                 size="small")


def _run_blocks(run: dict[str, Any]) -> list[Block]:
    ident = run_id(run)
    md = run.get("metadata") or {}
    meta_rows = [(k, _metadata_value(k, v)) for k, v in sorted(md.items()) if not isinstance(v, dict | list)]
    meta_rows += [(k, v) for key, value in sorted(md.items()) if isinstance(value, dict | list)
                  for k, v in flatten(value, key)]
    problems = [str(p) for p in run.get("problems") or []]
    meta_rows += [("file", str(run.get("file") or MISSING)), ("format", str(run.get("format") or MISSING)),
                  ("samples", fmt(run.get("samples"))), ("sample rate", fmt_si(run.get("sample_rate"), "Hz")),
                  ("duration", fmt_si(run.get("duration"), "s")), ("validation", _verdict(run))]
    meta_rows += [(f"problem {i}", p) for i, p in enumerate(problems, 1)]
    channels = tuple(
        (str(ch.get("name", MISSING)), *_channel_cells(ch)) for ch in run.get("channels") or []
        if isinstance(ch, dict)
    )
    blocks: list[Block] = [
        Heading(f"Run {ident}", 2),
        Table(f"Metadata and validation of run {ident}", ("Key", "Value"), tuple(meta_rows), widths=(1, 2.4),
              verdict_column=1, mono=(0,), size="small"),
    ]
    if channels:
        blocks.append(Table(f"Channels of run {ident}", ("Channel", "Unit", "Min", "Max", "Meaning"), channels,
                            widths=(1.5, 0.6, 0.8, 0.8, 3), mono=(0,), size="small"))
    return blocks


def _channel_cells(ch: dict[str, Any]) -> tuple[str, ...]:
    """Unit, min, max and meaning of a channel (min/max are in its engineering unit, as inspect states them)."""
    return (str(ch.get("unit") or MISSING), fmt(ch.get("minimum")), fmt(ch.get("maximum")),
            str(ch.get("description") or MISSING))


def build(ctx: Context) -> Section | None:
    runs = ctx.bench_runs()
    folders = ctx.of_kind("bench-inspect")
    if not folders:
        return None
    blocks: list[Block] = [Paragraph(
        f"{len(runs)} bench run(s) from {len(folders)} inspection folder(s). Values are shown in engineering "
        "units; a run passes validation when the workbench finds no problem in its channels and metadata.")]
    if runs:
        blocks.append(_overview(runs))
    for _, run in runs:
        blocks += _run_blocks(run)
    return Section(KIND, "Bench data", tuple(blocks))
