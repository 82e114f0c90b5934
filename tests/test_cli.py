"""The command line's contract: help, versions, exit codes."""

import subprocess
import sys

from workbench.cli import main


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "workbench", *args], capture_output=True, text=True)


def test_help_lists_the_program_and_exits_zero():
    out = run_cli("--help")
    assert out.returncode == 0
    assert "EHSA workbench" in out.stdout


def test_version_prints_the_numerical_dependencies(capsys):
    assert main(["--version"]) == 0
    printed = capsys.readouterr().out
    for name in ("workbench", "casadi", "scikit-sundae", "numpy", "scipy", "cvxpy", "osqp", "scikit-learn",
                 "control"):
        assert name in printed


def test_unknown_command_is_a_usage_error_with_code_2():
    out = run_cli("no-such-command")
    assert out.returncode == 2
    assert "No such command" in out.stderr
