"""Bench data: for every run of every `bench-inspect` folder, its metadata, channels and validation verdict."""

from __future__ import annotations

from typing import Any

from reports.context import Context
from reports.folders import Folder
from reports.model import MISSING, Block, Paragraph, Section, Table
from reports.sections._common import flatten, run_id, shown_path
from reports.units import as_number, fmt, fmt_percent, fmt_si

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
    """One row per run: the per-run metadata that matters, in engineering units (the rest: appendix)."""
    rows = []
    for _, run in runs:
        md = run.get("metadata") or {}
        rows.append((run_id(run), _date(md.get("date")), shown_path(str(run.get("file") or MISSING)),
                     fmt_percent(md.get("supply_fraction")), fmt_percent(md.get("load_fraction")),
                     fmt_si(md.get("leakage_setting"), "m^3/s", 3), fmt_si(md.get("oil_temperature"), "K", 3),
                     fmt_si(run.get("sample_rate"), "Hz", 3), fmt_si(run.get("duration"), "s", 3),
                     str(len(run.get("channels") or [])), _verdict(run)))
    return Table("Bench runs: conditions, acquisition and validation (all metadata: appendix)",
                 ("Run", "Date", "File", "Supply", "Load", "Leakage", "Oil", "Rate", "Duration", "Ch.",
                  "Validation"), tuple(rows), widths=(1.1, 0.8, 1.7, 0.55, 0.5, 0.75, 0.7, 0.7, 0.6, 0.35, 0.75),
                 mono=(2,), verdict_column=10, size="tiny")


def _date(value: Any) -> str:
    """The run's date (ISO date part), "—" when the rig did not record one."""
    text = str(value or "")
    return text[:10] if text else MISSING


def _problems(runs: list[tuple[Folder, dict[str, Any]]]) -> Table | None:
    rows = tuple((run_id(run), str(p)) for _, run in runs for p in run.get("problems") or [])
    if not rows:
        return None
    return Table("Validation problems of the bench runs", ("Run", "Problem"), rows, widths=(1, 4), size="small")


def _channels(runs: list[tuple[Folder, dict[str, Any]]]) -> Table | None:
    """Every channel once: its unit, meaning, in how many runs, and its range over them."""
    seen: dict[str, dict[str, Any]] = {}
    for _, run in runs:
        for ch in run.get("channels") or []:
            if not isinstance(ch, dict) or not isinstance(ch.get("name"), str):
                continue
            entry = seen.setdefault(ch["name"], {"unit": ch.get("unit"), "description": ch.get("description"),
                                                 "runs": 0, "min": None, "max": None})
            entry["runs"] += 1
            lo, hi = as_number(ch.get("minimum")), as_number(ch.get("maximum"))
            if lo is not None:
                entry["min"] = lo if entry["min"] is None else min(entry["min"], lo)
            if hi is not None:
                entry["max"] = hi if entry["max"] is None else max(entry["max"], hi)
    if not seen:
        return None
    rows = tuple((name, str(e["unit"] or MISSING), fmt(e["min"]), fmt(e["max"]), str(e["runs"]),
                  str(e["description"] or MISSING)) for name, e in seen.items())
    return Table("Channels recorded: range over all runs (engineering units)",
                 ("Channel", "Unit", "Min", "Max", "Runs", "Meaning"), rows,
                 widths=(1.4, 0.6, 0.8, 0.8, 0.4, 3), mono=(0,), size="small")


def run_metadata_table(run: dict[str, Any]) -> Table:
    """Every metadata key of one run (the appendix; one column pair, so a SHA-256 fits its cell)."""
    ident = run_id(run)
    md = run.get("metadata") or {}
    pairs = [(k, _metadata_value(k, v)) for k, v in sorted(md.items()) if not isinstance(v, dict | list)]
    pairs += [(k, v) for key, value in sorted(md.items()) if isinstance(value, dict | list)
              for k, v in flatten(value, key)]
    pairs += [("file", shown_path(str(run.get("file") or MISSING))), ("format", str(run.get("format") or MISSING)),
              ("samples", fmt(run.get("samples"))), ("validation", _verdict(run))]
    return Table(f"Metadata of run {ident}", ("Key", "Value"),
                 tuple((k, shown_path(v) if k == "source_file" else v) for k, v in pairs), widths=(1, 2.6),
                 mono=(0,), size="tiny")


def build(ctx: Context) -> Section | None:
    runs = ctx.bench_runs()
    folders = ctx.of_kind("bench-inspect")
    if not folders:
        return None
    blocks: list[Block] = [Paragraph(ctx.provenance_text()), Paragraph(
        f"{len(runs)} bench run(s) from {len(folders)} inspection folder(s). Values are shown in engineering "
        "units; a run passes validation when the workbench finds no problem in its channels and metadata. Every "
        "metadata key of every run is listed in the appendix.")]
    tables = (_overview(runs) if runs else None, _problems(runs), _channels(runs))
    blocks += [t for t in tables if t is not None]
    return Section(KIND, "Bench data", tuple(blocks))
