"""The `workbench` command line.

Each command lives in its own module of this package and registers itself through `register(app)`; each is a
few lines over a public Python function. Heavy libraries (casadi, matplotlib, dask) are imported inside the
commands so that `workbench --help` stays fast.

Exit codes: 0 success, 1 the computation failed, 2 bad input or usage.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

import typer
from rich.text import Text

from bench_data.errors import WorkbenchError
from workbench.cli.common import Verbosity, error_line, stderr

#: Modules of this package that register commands, in the order they appear in `--help`.
COMMAND_MODULES: list[str] = [
    "demo", "bench", "bench_generate", "simulate", "fit", "linearize", "report", "doe", "phm", "export_fmu",
    "design_test",
]

app = typer.Typer(
    name="workbench",
    help="EHSA workbench: bench data, CasADi model, calibration, linear analysis, PHM and reports.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version_callback(value: bool) -> None:
    if value:
        from bench_data.results import dependency_versions
        from workbench import __version__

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


def _run_folding_warnings(argv: list[str] | None) -> object:
    """Run the app with Python warnings of the libraries held back: after a workbench error they are folded
    into its one line (as a count; -v prints them), after success each distinct one is printed once."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:  # the filters in force decide what is recorded
        try:
            args = hoist_global_flags(sys.argv[1:] if argv is None else argv)
            rc = polish(typer.main.get_command(app)).main(args=args, prog_name="workbench",
                                                          standalone_mode=False)
        except WorkbenchError as err:
            if caught and Verbosity.level > 0:
                for w in caught:
                    stderr.print(f"[dim]library warning: {w.category.__name__}: {w.message}[/dim]")
            if caught:
                err.args = (f"{error_line(err)} ({len(caught)} library warning(s) held back; -v shows them)",)
                err.folded = True
            raise
    if Verbosity.level >= 0:
        for text in dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught):
            stderr.print(f"warning: {text}", highlight=False)
    return rc


#: The global options, accepted after the subcommand too (`workbench simulate ... -q`): moved to the front.
GLOBAL_FLAGS = frozenset({"-q", "--quiet", "-v", "-vv", "-vvv", "--verbose"})


def hoist_global_flags(argv: list[str]) -> list[str]:
    """`argv` with -q/-v (and their long forms) given after the subcommand moved before it, where the app's
    callback reads them; everything after a `--` is left alone."""
    argv = list(argv)
    end = argv.index("--") if "--" in argv else len(argv)
    flags = [a for a in argv[:end] if a in GLOBAL_FLAGS]
    rest = [a for a in argv[:end] if a not in GLOBAL_FLAGS]
    return flags + rest + argv[end:]


def _is_option(param: Any) -> bool:
    return getattr(param, "param_type_name", "") == "option"


def polish(group: Any) -> Any:
    """The click command of the app, made to teach: every subcommand shows its examples
    (`workbench.cli.examples`) below its help, and each option names what it takes (a flag shows none)."""
    from workbench.cli.examples import PLACEHOLDERS, epilog

    def visit(cmd: Any, path: str) -> None:
        for name, sub in getattr(cmd, "commands", {}).items():
            visit(sub, f"{path} {name}".strip())
        for p in cmd.params:
            if _is_option(p) and p.metavar is None:
                if p.is_flag or getattr(p, "count", False):
                    p.metavar = ""
                else:
                    p.metavar = next((PLACEHOLDERS[o] for o in p.opts if o in PLACEHOLDERS), None)
        try:  # the --help option is made on first use; make it now and give it no placeholder
            help_option = cmd.get_help_option(cmd.context_class(cmd))
            if help_option is not None:
                help_option.metavar = ""
        except Exception:  # noqa: BLE001 (cosmetic only: a click without this API keeps its display)
            pass
        text = epilog(path) if path and not getattr(cmd, "commands", None) else None
        if text and not cmd.epilog:
            cmd.epilog = text

    visit(group, "")
    return group


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script: runs the app, turning workbench errors into one line and a code."""
    try:
        rc = _run_folding_warnings(argv)
    except WorkbenchError as err:
        line = err.args[0] if getattr(err, "folded", False) else error_line(err)
        stderr.print(Text.assemble(("error: ", "red"), line), highlight=False)
        return err.exit_code
    except typer.Exit as stop:
        return stop.exit_code
    except (typer.Abort, KeyboardInterrupt):
        # Ctrl-C: the result folder being written is removed on the way out (ResultFolder), the sweep engine's
        # local workers stop with their driver.
        return _interrupted()
    except Exception as err:
        # Usage errors of click (which typer may vendor) print themselves and carry their exit code (2).
        if callable(getattr(err, "show", None)) and isinstance(getattr(err, "exit_code", None), int):
            err.show()
            return err.exit_code
        raise
    if rc == INTERRUPTED:  # click turns a Ctrl-C in a command into this exit code
        return _interrupted()
    return rc if isinstance(rc, int) else 0


#: Exit code of a command stopped by Ctrl-C (128 + SIGINT, the shell's convention).
INTERRUPTED = 130


def _interrupted() -> int:
    stderr.print("interrupted: the result folder being written was removed; nothing was written")
    return INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
