"""`workbench demo`: the whole chain on the shipped reference campaign (inspect -> fit -> linearize -> fleet ->
diagnose -> prognose -> doe -> report), with per-stage progress and ETA and a closing table of headline figures."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from workbench.cli.common import JSON_OPTION, emit, progress, stdout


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

    with progress() as bar:
        task = bar.add_task("demo", total=len(STAGES))

        def on_progress(p) -> None:
            bar.update(task, completed=p.index + p.stage_fraction, description=p.line())

        result = run_demo(out, quick=quick, workers=workers, progress=on_progress)
        bar.update(task, completed=len(STAGES), description="demo: done")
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
