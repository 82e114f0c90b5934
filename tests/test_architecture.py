"""The package graph keeps the one-way flow of ../shared/DESIGN.md, and library errors speak Python, not flags.

    bench_data  <-  workbench  <-  identification  <-  phm        reports reads result folders

Each package may import only those to its left; `reports` never imports `identification` or `phm`; nothing but
the command line itself (and the demo's orchestration) imports `workbench.cli`. Imports inside functions count.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ORDER = {"bench_data": 0, "workbench": 1, "identification": 2, "phm": 3}
PACKAGES = (*ORDER, "reports")
#: Modules allowed to import everything: the command line and the demo's orchestration.
ORCHESTRATION = ("workbench/cli/", "workbench/demo.py", "workbench/__main__.py")


def _modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
    return names


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def edges_against_layering(package: str) -> list[str]:
    """'file: module' for every import of `package`'s modules that goes against the flow."""
    bad = []
    for path in _modules(package):
        rel = _rel(path)
        if rel.startswith(ORCHESTRATION):
            continue
        for module in _imports(path):
            top = module.split(".")[0]
            if top == package:
                if module.startswith("workbench.cli"):
                    bad.append(f"{rel}: {module}")
                continue
            upward = package in ORDER and top in ORDER and ORDER[top] > ORDER[package]
            reports_reach = package == "reports" and top in ("identification", "phm")
            if upward or reports_reach or module.startswith("workbench.cli"):
                bad.append(f"{rel}: {module}")
    return bad


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_goes_against_the_flow(package):
    assert edges_against_layering(package) == []


def test_the_layering_check_sees_an_upward_import_inside_a_function(tmp_path, monkeypatch):
    """The check itself can fail: a function-level upward import in a copy of bench_data is reported."""
    fake = tmp_path / "bench_data"
    fake.mkdir()
    (fake / "leak.py").write_text("def f():\n    from workbench.model import build_model\n    return 1\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    assert edges_against_layering("bench_data") == ["bench_data/leak.py: workbench.model"]


_FLAG = re.compile(r"(^|[\s'\"(])--[a-z][a-z-]+")
_ERRORS = {"BadInputError", "ComputationError", "WorkbenchError"}


def flag_mentions(path: Path) -> list[str]:
    """Lines where an error raised in `path` names a command-line flag in its text."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        name = getattr(node.func, "id", getattr(node.func, "attr", "")) if isinstance(node, ast.Call) else ""
        if name not in _ERRORS:
            continue
        for arg in node.args:
            for const in ast.walk(arg):
                if isinstance(const, ast.Constant) and isinstance(const.value, str) and _FLAG.search(const.value):
                    found.append(f"{_rel(path)}:{node.lineno}: {const.value!r}")
    return found


def test_no_library_error_names_a_flag():
    library = [p for pkg in PACKAGES for p in _modules(pkg) if not _rel(p).startswith(ORCHESTRATION)]
    assert [line for p in library for line in flag_mentions(p)] == []


def test_the_flag_check_catches_a_flag_in_an_error(tmp_path, monkeypatch):
    bad = tmp_path / "mod.py"
    bad.write_text('from bench_data.errors import BadInputError\nraise BadInputError("--rate", f"x {1}")\n')
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    assert flag_mentions(bad) == ["mod.py:2: '--rate'"]


def test_the_cli_maps_library_arguments_to_its_flags():
    from bench_data.errors import BadInputError
    from workbench.cli.common import error_line

    assert error_line(BadInputError("leakage_load", "needs a load")) == "--leakage-load: needs a load"
    assert error_line(BadInputError("params_file", "x")) == "--params-file: x"
    assert error_line(BadInputError("run.csv: channel p1", "bad")) == "run.csv: channel p1: bad"


@pytest.mark.parametrize("package", ["bench_data", "workbench", "workbench.model", "workbench.simulation",
                                     "workbench.linear", "workbench.virtual_bench", "identification", "reports",
                                     "phm"])
def test_every_package_lists_its_public_names(package):
    import importlib

    module = importlib.import_module(package)
    assert isinstance(getattr(module, "__all__", None), list | tuple), f"{package} has no __all__"
    for name in module.__all__:
        assert getattr(module, name) is not None
