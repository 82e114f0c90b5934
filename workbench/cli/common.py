"""What every command shares: the consoles, the verbosity, and printing a result as text or JSON.

Commands print their results to stdout (as JSON with `--json`) and progress and diagnostics to stderr, so a
script can pipe `workbench ... --json` straight into `jq`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Annotated, Any

import typer
from rich.console import Console

stdout = Console(soft_wrap=True)
stderr = Console(stderr=True, soft_wrap=True)


class Verbosity:
    """Global -v/-q level: 0 normal, >0 more detail, <0 quiet (no progress bars)."""

    level = 0


JSON_OPTION = typer.Option(False, "--json", help="Print the result as JSON on stdout.")
OverwriteOption = Annotated[bool, typer.Option(
    "--overwrite", help="Replace an earlier result folder of the workbench at --out (nothing else is replaced)."
)]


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
        from bench_data.results import to_jsonable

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


#: Python arguments of the library functions that a command exposes as flags of another spelling; any other
#: argument in `FLAG_ARGUMENTS` is the flag `--name-with-dashes`. The one place where arguments become flags.
FLAG_SPELLING = {"params_file": "--params-file", "channel_map": "--channel-map", "n_particles": "--particles",
                 "n_trajectories": "--trajectories"}
FLAG_ARGUMENTS = frozenset({
    "resample", "unit", "pressures", "leakage_pressures", "loads", "leakage_load", "leakages", "duration",
    "workers", "threads", "sweep", "scenario", "rate", "method", "rtol", "step", "holdout", "params", "at", "seed",
    "config", "units", "mat_version", "params_file", "channel_map", "requirements", "scheduler", "actuators",
    "flight_hours", "alpha", "beta", "lam", "forgetting", "growth", "resampling", "feature", "n_particles",
    "n_trajectories", "parameters", "criterion", "restarts",
})


def flag_for(where: str) -> str:
    """The flag of a library argument name (`leakage_load` -> `--leakage-load`); anything else unchanged."""
    if where in FLAG_SPELLING:
        return FLAG_SPELLING[where]
    return f"--{where.replace('_', '-')}" if where in FLAG_ARGUMENTS else where


def error_line(err: Exception) -> str:
    """The one stderr line of a workbench error, with a library argument named by its flag."""
    from bench_data.errors import BadInputError

    if isinstance(err, BadInputError):
        return f"{flag_for(err.where)}: {err.what}"
    return str(err)
