"""`workbench demo`: the whole chain on the shipped reference campaign (inspect -> fit -> linearize -> fleet ->
diagnose -> prognose -> doe -> report), with per-stage progress and ETA and a closing table of headline figures."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from workbench.cli.common import JSON_OPTION, ProgressReporter, emit, stdout


def register(app: typer.Typer) -> None:
    app.command("demo")(demo_command)


def demo_command(
    out: Annotated[Path, typer.Option("--out", help="Folder for the stage results and the report.")] = Path(
        "demo-out"
    ),
    quick: Annotated[bool, typer.Option("--quick", help="Fewer runs, shorter fit windows, a reduced fleet and "
                                        "an 8-point sweep (about 2 minutes).")] = False,
    workers: Annotated[int, typer.Option("--workers", help="Worker processes of the fleet and DOE sweeps.")] = 2,
    as_json: bool = JSON_OPTION,
) -> None:
    """Inspect the reference campaign, calibrate the model, analyse its pressure gain, simulate, diagnose and
    prognose a fleet of the calibrated unit, run a tolerance sweep and issue the report."""
    from workbench.demo import STAGES, run_demo

    # The one progress display: a bar on a terminal; redirected, a plain line at every stage and at least every
    # 10 s (the heartbeat: the fit reports only its start and end), with the demo's own ETA counted down.
    with ProgressReporter("demo", len(STAGES), heartbeat=True) as reporter:

        def on_progress(p) -> None:
            share = f" {100 * p.stage_fraction:.0f} %" if 0 < p.stage_fraction < 1 else ""
            detail = f", {p.detail}" if p.detail else ""
            new_stage = p.index != reporter.done or p.stage_fraction == 0  # its line at once
            reporter.update(p.index, len(STAGES), f"stage {min(p.index + 1, len(STAGES))}/{len(STAGES)} "
                            f"{p.stage}{share}{detail}", eta=p.eta_s, now=new_stage)

        result = run_demo(out, quick=quick, workers=workers, progress=on_progress)
        reporter.update(len(STAGES), len(STAGES), "every stage done", eta=0.0)
    payload = {"out": str(result.out), "report": str(result.report), "headline": result.headline,
               "stages": {s.name: round(s.seconds, 2) for s in result.stages},
               "stages_cpu": {s.name: round(s.cpu_seconds, 2) for s in result.stages}}
    emit(payload, as_json, _render)


def _render(payload: dict) -> None:
    from rich.table import Table

    table = Table(title="EHSA workbench demo: headline figures")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for name, value in payload["headline"].items():
        table.add_row(name, _fmt(value))
    for name, seconds in payload["stages"].items():
        table.add_row(f"time: {name} (s)", f"{seconds:.1f}")
    stdout.print(table)
    stdout.print(f"report: [bold]{payload['report']}[/bold]")


def _fmt(value: object) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
