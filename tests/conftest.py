"""Test-session hygiene: nothing the suite writes lands in the user's cache folder or the working directory.

- the compiled-code cache of `workbench.simulation.compile` (`WORKBENCH_CODEGEN_CACHE`, otherwise
  `~/.cache/ehsa-workbench/codegen`) and
- hypothesis's example database and home folder (otherwise `.hypothesis/` in the working directory)

go to one temporary folder per test session, removed when the session ends. The variables are set in
`os.environ` when this file is imported, before any test runs, so the CLI subprocesses the tests start inherit
them too. Under pytest-xdist the controller's folder is shared by its workers (they inherit the variable; the
cache writes are atomic, `bench_data.atomic`), so each model is still compiled once per session.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

_SESSION_ENV = "EHSA_TEST_SESSION_DIR"

if os.environ.get(_SESSION_ENV) and Path(os.environ[_SESSION_ENV]).is_dir():
    SESSION_DIR = Path(os.environ[_SESSION_ENV])  # an xdist worker: the controller owns and removes it
else:
    SESSION_DIR = Path(tempfile.mkdtemp(prefix="ehsa-test-session-"))
    os.environ[_SESSION_ENV] = str(SESSION_DIR)
    atexit.register(shutil.rmtree, SESSION_DIR, True)

os.environ["WORKBENCH_CODEGEN_CACHE"] = str(SESSION_DIR / "codegen")

from hypothesis import settings  # noqa: E402  (after the environment is set)
from hypothesis.configuration import set_hypothesis_home_dir  # noqa: E402
from hypothesis.database import DirectoryBasedExampleDatabase  # noqa: E402

set_hypothesis_home_dir(str(SESSION_DIR / "hypothesis"))
settings.register_profile("ehsa-session",
                          database=DirectoryBasedExampleDatabase(str(SESSION_DIR / "hypothesis" / "examples")))
settings.load_profile("ehsa-session")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def repository_copy(tmp_path, monkeypatch):
    """A working folder whose shipped data folders link to the repository's: commands run as a user types them
    from the repository root, and write only into the test's own folder."""
    for name in ("bench_data", "examples", "reports", "phm"):
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture(scope="session")
def examples_session(tmp_path_factory):
    """Every help example and README line run once (tests/examples_session.py), for the examples' tests and the
    demo's: (scratch folder, {line: (exit code, stderr, CPU s, wall s)}, {"demo": (DemoResult, events)})."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from examples_session import run_session

    folder = tmp_path_factory.mktemp("session")
    for name in ("bench_data", "examples", "reports", "phm", "tests"):
        (folder / name).symlink_to(ROOT / name, target_is_directory=True)
    return run_session(folder)
