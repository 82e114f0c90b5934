"""Errors shared by every layer of the workbench.

`BadInputError` is raised for anything the user can fix (a file, a channel, a key, a flag); the CLI turns it into
one line on stderr and exit code 2. It lives in `bench_data`, the lowest layer, so every package can raise it
without importing upward.
"""

from __future__ import annotations


class WorkbenchError(Exception):
    """Base class of the errors the CLI reports without a traceback."""

    exit_code = 1


class BadInputError(WorkbenchError, ValueError):
    """Bad input: a file, channel, key or value the user supplied is wrong. Exit code 2."""

    exit_code = 2

    def __init__(self, where: str, what: str):
        self.where = str(where)
        self.what = what
        super().__init__(f"{self.where}: {what}")


class ComputationError(WorkbenchError, RuntimeError):
    """A computation (solver, integrator) failed on valid input. Exit code 1."""

    exit_code = 1


class EnvironmentProblem(WorkbenchError):  # noqa: N818 (a problem of the machine, not an error of the user)
    """The machine stopped a valid command: a full or read-only disk, a missing compiler. Exit code 1."""

    exit_code = 1

    def __init__(self, where: str, what: str):
        self.where = str(where)
        self.what = what
        super().__init__(f"{self.where}: {what}")
