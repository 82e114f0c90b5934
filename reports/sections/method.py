"""Method: rig, sensors and rates; algorithms and their settings; the test matrix (supply x load x leakage)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from bench_data.channels import CHANNELS
from reports.context import Context
from reports.model import MISSING, Block, Paragraph, Section, Table
from reports.sections._common import flatten, run_id
from reports.units import as_number, fmt_percent, fmt_si

KIND = "method"
ORDER = 30


def _run_conditions(ctx: Context) -> list[dict[str, Any]]:
    """(supply fraction, load fraction, leakage) of every run: bench metadata, else the fit summary's runs."""
    runs = [dict(run["metadata"], _id=run_id(run)) for _, run in ctx.bench_runs() if run.get("metadata")]
    if not runs:
        runs = [dict(run, _id=run_id(run)) for f in ctx.of_kind("fit")
                for run in f.summary.get("runs") or [] if isinstance(run, dict)]
    return runs


def test_matrix(runs: Iterable[dict[str, Any]]) -> Table | None:
    """Supply (rows) x load (columns); each cell lists the leakage settings run there and how many runs."""
    cells: dict[tuple[str, str], list[str]] = {}
    supplies: dict[str, float] = {}
    loads: dict[str, float] = {}
    for run in runs:
        supply, load = fmt_percent(run.get("supply_fraction")), fmt_percent(run.get("load_fraction"))
        supplies[supply] = as_number(run.get("supply_fraction")) or -1.0
        loads[load] = as_number(run.get("load_fraction")) or -1.0
        cells.setdefault((supply, load), []).append(fmt_si(run.get("leakage_setting"), "m^3/s", 3))
    if not cells:
        return None
    load_cols = sorted(loads, key=loads.get)
    rows = []
    for supply in sorted(supplies, key=supplies.get):
        row = [supply]
        for load in load_cols:
            leaks = cells.get((supply, load), [])
            distinct = sorted(set(leaks), key=lambda text: (len(text), text))
            row.append(f"{len(leaks)} run(s): leak {', '.join(distinct)}" if leaks else MISSING)
        rows.append(tuple(row))
    return Table("Test matrix: supply pressure (rows) x load level (columns), injected leakage per cell",
                 ("Supply (% nominal)", *(f"Load {c} of stall" for c in load_cols)), tuple(rows),
                 size="small")


def _rig(ctx: Context) -> list[Table]:
    runs = ctx.bench_runs()
    if not runs:
        return []
    rows = []
    for _, run in runs:
        md = run.get("metadata") or {}
        extra = md.get("extra") if isinstance(md.get("extra"), dict) else {}
        rows.append((run_id(run), str(extra.get("rig") or MISSING), fmt_si(run.get("sample_rate"), "Hz", 4),
                     fmt_si(md.get("nominal_supply_pressure"), "Pa", 4),
                     fmt_si(md.get("oil_temperature"), "K", 3), str(md.get("stimulus") or MISSING)))
    rig = Table("Rig, acquisition and stimulus of each run",
                ("Run", "Rig", "Sample rate", "Nominal supply", "Oil temperature", "Stimulus"), tuple(rows),
                widths=(1.2, 1, 0.8, 0.9, 0.9, 2), size="small")
    seen: dict[str, set[str]] = {}
    for _, run in runs:
        for ch in run.get("channels") or []:
            if isinstance(ch, dict) and isinstance(ch.get("name"), str):
                seen.setdefault(ch["name"], set()).add(fmt_si(run.get("sample_rate"), "Hz", 4))
    order = list(CHANNELS)
    sensor_rows = tuple(
        (name, CHANNELS[name].description if name in CHANNELS else MISSING,
         CHANNELS[name].eng_unit if name in CHANNELS else MISSING, ", ".join(sorted(rates)))
        for name, rates in sorted(seen.items(), key=lambda kv: order.index(kv[0]) if kv[0] in order else 99)
    )
    sensors = Table("Sensors and channels recorded", ("Channel", "Sensor / meaning", "Unit", "Rate"),
                    sensor_rows, widths=(1.2, 3, 0.6, 0.8), mono=(0,), size="small")
    return [rig, sensors] if sensor_rows else [rig]


def _algorithms(ctx: Context) -> list[Table]:
    tables = []
    for f in ctx.of_kind("fit", "linearize", "simulate"):
        method = f.summary.get("method")
        if isinstance(method, dict) and method:
            tables.append(Table(f"Algorithm and settings of {f.name} ({f.kind})", ("Setting", "Value"),
                                tuple(flatten(method)), widths=(1.3, 2), mono=(0,), size="small"))
    return tables


def build(ctx: Context) -> Section | None:
    if not ctx.of_kind("bench-inspect", "fit", "simulate", "linearize"):
        return None
    where = ("were produced on the EHSA workbench's virtual bench (simulated, not recorded on a unit)"
             if ctx.simulated_data() else "were recorded on the unit under test")
    blocks: list[Block] = [Paragraph(
        f"The bench runs {where} at the supply pressures, load levels and injected leakages of the test matrix "
        "below; the workbench algorithms and their settings are those recorded in each result folder. "
        + ctx.provenance_text())]
    blocks += _rig(ctx)
    matrix = test_matrix(_run_conditions(ctx))
    blocks += [matrix] if matrix else [Paragraph("No run conditions are recorded in the result folders given.")]
    blocks += _algorithms(ctx) or [Paragraph("No algorithm settings beyond the configuration are recorded.")]
    return Section(KIND, "Method and test matrix", tuple(blocks))
