"""The `workbench` command line.

Each command lives in its own module of this package and registers itself through `register(app)`; each is a
few lines over a public Python function. Heavy libraries (casadi, matplotlib, dask) are imported inside the
commands so that `workbench --help` stays fast.

Exit codes: 0 success, 1 the computation failed, 2 bad input or usage.
"""

from __future__ import annotations

import importlib
import sys

import typer
from rich.text import Text

from bench_data.errors import WorkbenchError
from workbench.cli.common import Verbosity, stderr

#: Modules of this package that register commands, in the order they appear in `--help`.
COMMAND_MODULES: list[str] = ["demo", "bench", "bench_generate", "simulate", "fit", "linearize", "report", "doe",
                              "phm"]

app = typer.Typer(
    name="workbench",
    help="EHSA workbench: bench data, CasADi model, calibration, linear analysis, PHM and reports.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version_callback(value: bool) -> None:
    if value:
        from workbench import __version__
        from workbench.results import dependency_versions

        typer.echo(f"workbench {__version__}")
        for name, version in dependency_versions(
            ["casadi", "scikit-sundae", "numpy", "scipy", "cvxpy", "osqp", "scikit-learn", "control"]
        ).items():
            typer.echo(f"  {name} {version}")
        raise typer.Exit(0)


@app.callback()
def _global(
    verbose: int = typer.Option(0, "--verbose", "-v", count=True, help="More detail on stderr."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Only results and errors."),
    version: bool = typer.Option(
        False, "--version", callback=_version_callback, is_eager=True, help="Show versions and exit."
    ),
) -> None:
    Verbosity.level = -1 if quiet else verbose


for _name in COMMAND_MODULES:
    importlib.import_module(f"workbench.cli.{_name}").register(app)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script: runs the app, turning workbench errors into one line and a code."""
    try:
        rc = app(args=argv, standalone_mode=False)
    except WorkbenchError as err:
        stderr.print(Text.assemble(("error: ", "red"), str(err)), highlight=False)
        return err.exit_code
    except typer.Exit as stop:
        return stop.exit_code
    except typer.Abort:
        stderr.print("aborted")
        return 1
    except Exception as err:
        # Usage errors of click (which typer may vendor) print themselves and carry their exit code (2).
        if callable(getattr(err, "show", None)) and isinstance(getattr(err, "exit_code", None), int):
            err.show()
            return err.exit_code
        raise
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":
    sys.exit(main())
