"""Names from data never become paths unchecked (issue 15, item 2).

Writing side: `bench_data.paths.safe_name` maps any run id / test id / metadata string to a file name of a
safe character set, unique within a folder; `workbench fit` names its overlay figures through it. Reading side:
a file name a result folder's summary gives (`solver_log`, `correlation`, `figures[].file`) must resolve
inside that folder, or the report refuses the folder.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench_data.checksums import SELF_DIGEST_KEY, manifest_digest
from bench_data.errors import BadInputError
from bench_data.paths import MAX_NAME, inside, safe_name
from bench_data.results import ResultFolder, folder_files
from identification.report import overlay_stems

ROOT = Path(__file__).resolve().parents[1]
SAFE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "workbench", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)


# --- writing side -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["../../../../outside/EVIL", "/etc/passwd", "..", ".", "", "a/b\\c", "CON",
                                  "nul.txt", "x\x00y", "\n", "é" * 200, ".hidden", "-rf"])
def test_hostile_names_become_one_safe_component(text):
    name = safe_name(text)
    assert SAFE.fullmatch(name), name
    assert len(name) <= MAX_NAME
    assert name not in (".", "..") and "/" not in name and "\\" not in name
    assert name.split(".")[0].lower() not in ("con", "nul")


def test_ordinary_ids_are_kept_and_different_texts_stay_apart():
    assert safe_name("T01-nominal") == "T01-nominal"
    assert safe_name("run_13_s100_l30_q2p00") == "run_13_s100_l30_q2p00"
    # "a/b" and "a_b" would both sanitise to "a_b": the changed one carries a hash of its original text
    assert safe_name("a/b") != safe_name("a_b") == "a_b"
    taken: set[str] = set()
    names = [safe_name(t, taken) for t in ("run", "RUN", "run", "a:b", "a:b")]
    assert len({n.lower() for n in names}) == 5  # unique, also on case-insensitive file systems
    assert names[:3] == ["run", "RUN_2", "run_3"]


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.text(min_size=0, max_size=40), min_size=1, max_size=6))
def test_every_path_written_from_data_stays_under_out(ids):
    """Run ids from data (here: any strings) name the overlay figures of a fit folder, as `write_fit_folder`
    does; every file written lies under `out`, one per distinct id, and nothing appears beside it."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "out").mkdir()
        (root / "out" / "deeper").mkdir()
        out = root / "out" / "deeper" / "fit"
        stems = overlay_stems(list(dict.fromkeys(ids)))
        with ResultFolder(out, command="fit") as rf:
            for stem in stems.values():
                rf.file(f"{stem}.svg").write_text("<svg/>", encoding="utf-8")
            rf.write_summary({"figures": [{"file": s} for s in stems.values()]})
        written = [Path(d) / f for d, _, files in os.walk(root) for f in files]
        assert all(out in p.parents for p in written), written
        assert len([p for p in written if p.suffix == ".svg"]) == len(stems)
        assert sorted(os.listdir(root / "out" / "deeper")) == ["fit"]


def test_the_result_folder_refuses_a_name_that_leaves_it(tmp_path):
    with pytest.raises(BadInputError, match="file name leaves the result folder"), \
            ResultFolder(tmp_path / "r", command="fit") as rf:
        rf.file("../../outside.txt")
    assert sorted(os.listdir(tmp_path)) == []


# --- reading side -------------------------------------------------------------------------------------------


def test_inside_refuses_escapes_and_symlinks(tmp_path):
    (tmp_path / "f").mkdir()
    (tmp_path / "f" / "ok.log").write_text("x")
    (tmp_path / "f" / "link.log").symlink_to("/etc/passwd")
    assert inside(tmp_path / "f", "ok.log", key="solver_log") == (tmp_path / "f" / "ok.log").resolve()
    for name in ("../../../../etc/passwd", "/etc/passwd", "link.log", "sub/../../x", "C:\\x"):
        with pytest.raises(BadInputError, match="which is not a file inside the folder"):
            inside(tmp_path / "f", name, key="solver_log")


def resign(folder: Path) -> None:
    """Record the folder's files and the manifest's digest again, as a careful forger would: the folder then
    passes the SHA-256 checks and only the path rules can refuse it."""
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files"] = folder_files(folder)
    manifest[SELF_DIGEST_KEY] = manifest_digest(manifest)
    (folder / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")


@pytest.fixture()
def fit_folder(tmp_path):
    from report_examples import make_fit

    return make_fit(tmp_path / "fit", figures=False)


@pytest.mark.parametrize("key, value, shown", [
    ("solver_log", "../../../../etc/passwd", "key 'summary.json: solver_log' names '../../../../etc/passwd'"),
    ("correlation", "/etc/passwd", "key 'summary.json: correlation' names '/etc/passwd'"),
    ("figures", [{"file": "../../x", "caption": "c"}], "key 'summary.json: figures[0].file' names '../../x.svg'"),
])
def test_the_report_refuses_a_folder_naming_files_outside_it(fit_folder, key, value, shown):
    from reports import build_document

    summary = json.loads((fit_folder / "summary.json").read_text())
    summary[key] = value
    (fit_folder / "summary.json").write_text(json.dumps(summary))
    resign(fit_folder)
    with pytest.raises(BadInputError) as err:
        build_document([fit_folder])
    assert str(err.value) == f"{fit_folder}: {shown}, which is not a file inside the folder"


def test_a_solver_log_symlinked_outside_is_refused_on_the_command_line(fit_folder, tmp_path):
    """A listed file that is a symbolic link out of the folder is refused by the evidence check (before the
    summary is read for names)."""
    (fit_folder / "solver.log").unlink()
    (fit_folder / "solver.log").symlink_to("/etc/passwd")
    resign(fit_folder)
    done = _run("report", str(fit_folder), "--out", "r.pdf", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"error: {fit_folder}: key 'manifest.json: files' names 'solver.log', which is not a file inside the "
        "folder"]
    assert not (tmp_path / "r.pdf").exists()
