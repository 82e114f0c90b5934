"""What every command shares: the consoles, the verbosity, and printing a result as text or JSON.

Commands print their results to stdout (as JSON with `--json`) and progress and diagnostics to stderr, so a
script can pipe `workbench ... --json` straight into `jq`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import typer
from rich.console import Console

stdout = Console(soft_wrap=True)
stderr = Console(stderr=True, soft_wrap=True)


class Verbosity:
    """Global -v/-q level: 0 normal, >0 more detail, <0 quiet (no progress bars)."""

    level = 0


JSON_OPTION = typer.Option(False, "--json", help="Print the result as JSON on stdout.")


def info(message: str) -> None:
    """A progress or status line on stderr, hidden by -q."""
    if Verbosity.level >= 0:
        stderr.print(message)


def debug(message: str) -> None:
    """A detail line on stderr, shown with -v."""
    if Verbosity.level > 0:
        stderr.print(f"[dim]{message}[/dim]")


def emit(result: Any, as_json: bool, render: Callable[[Any], None]) -> None:
    """Print `result` as JSON, or through `render` as rich text."""
    if as_json:
        from workbench.results import to_jsonable

        typer.echo(json.dumps(to_jsonable(result), indent=2, sort_keys=True))
    else:
        render(result)


def progress():
    """A rich progress bar on stderr (disabled with -q)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        console=stderr, disable=Verbosity.level < 0, transient=False,
    )
