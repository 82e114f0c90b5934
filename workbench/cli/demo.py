"""`workbench demo`: the main job on the shipped reference campaign (inspect -> fit -> linearize -> report)."""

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
    quick: Annotated[bool, typer.Option("--quick", help="Fewer runs, shorter records (about a minute).")] = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Inspect the reference campaign, calibrate the model, analyse its pressure gain and issue the report."""
    from workbench.demo import run_demo

    stages = ("inspect", "fit", "linearize", "report")
    with progress() as bar:
        task = bar.add_task("demo", total=len(stages))

        def on_stage(name: str) -> None:
            done = stages.index(name)
            bar.update(task, completed=done, description=f"demo: {name} ({done + 1}/{len(stages)})")

        result = run_demo(out, quick=quick, on_stage=on_stage)
        bar.update(task, completed=len(stages), description="demo: done")
    payload = {"out": str(result.out), "report": str(result.report), "headline": result.headline,
               "stages": {s.name: round(s.seconds, 2) for s in result.stages}}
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
