"""The one output policy (`bench_data.results`): the workbench never replaces what it did not write.

Library-level cases run in-process; the cases a user meets first (`--out` on the input folder, on a folder of
documents, on a file, on `.`) go through the real command line and check that every byte of the user's files
is still there.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from tmpfs import mounted_tmpfs

from bench_data.errors import BadInputError
from bench_data.results import MANIFEST, ResultFolder, check_output, clean_stale, is_result_folder

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "bench_data" / "samples" / "runs" / "nominal_sine.parquet"


def _write(out: Path, overwrite: bool = False, text: str = "1") -> None:
    with ResultFolder(out, command="test", overwrite=overwrite) as rf:
        rf.write_summary({"value": text})


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_new_folder_is_written_with_its_files_hashed(tmp_path):
    out = tmp_path / "r"
    _write(out)
    manifest = json.loads((out / MANIFEST).read_text())
    from bench_data.checksums import sha256_file

    assert manifest["files"] == {"summary.json": sha256_file(out / "summary.json")}
    assert is_result_folder(out)
    assert [p.name for p in tmp_path.iterdir()] == ["r"]  # no temporary, no lock left


def test_an_earlier_result_is_replaced_only_with_overwrite(tmp_path):
    out = tmp_path / "r"
    _write(out, text="first")
    with pytest.raises(BadInputError) as err:
        _write(out, text="second")
    assert str(err.value) == f"{out}: holds an earlier result (replaced only when overwriting is asked for)"
    assert json.loads((out / "summary.json").read_text())["value"] == "first"
    _write(out, overwrite=True, text="second")
    assert json.loads((out / "summary.json").read_text())["value"] == "second"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_a_users_folder_is_refused_even_with_overwrite(tmp_path):
    out = tmp_path / "documents"
    out.mkdir()
    (out / "letter.txt").write_text("keep me")
    with pytest.raises(BadInputError) as err:
        _write(out, overwrite=True)
    assert str(err.value) == f"{out}: exists and is not a result folder of the workbench; refusing to touch it"
    assert _snapshot(out) == {"letter.txt": b"keep me"}


def test_a_file_an_input_folder_and_the_working_folder_are_refused(tmp_path, monkeypatch):
    target = tmp_path / "existing.txt"
    target.write_text("data")
    with pytest.raises(BadInputError, match="exists and is not a folder; refusing to replace it$"):
        check_output(target, overwrite=True)
    inputs = tmp_path / "campaign"
    inputs.mkdir()
    (inputs / "run.csv").write_text("x")
    with pytest.raises(BadInputError, match="contains the input"):
        check_output(inputs, [inputs / "run.csv"], overwrite=True)
    monkeypatch.chdir(inputs)
    with pytest.raises(BadInputError, match="is the working folder or one of its parents"):
        check_output(Path("."), overwrite=True)
    assert target.read_text() == "data" and (inputs / "run.csv").read_text() == "x"


def test_an_empty_folder_is_filled(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    _write(out)
    assert is_result_folder(out)


def test_a_failed_write_leaves_nothing(tmp_path):
    out = tmp_path / "r"
    with pytest.raises(RuntimeError), ResultFolder(out, command="test") as rf:
        rf.write_summary({"a": 1})
        raise RuntimeError("solver failed")
    assert list(tmp_path.iterdir()) == []


def test_a_file_name_leaving_the_folder_is_refused(tmp_path):
    with pytest.raises(BadInputError, match="file name leaves the result folder"), \
            ResultFolder(tmp_path / "r", command="test") as rf:
        rf.file("../../outside.txt")
    assert not (tmp_path / "outside.txt").exists()


def _dead_pid() -> int:
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    return int(done.stdout)


def test_temporaries_of_dead_processes_are_collected_and_live_ones_kept(tmp_path):
    out = tmp_path / "r"
    dead = tmp_path / f".r.tmp-{_dead_pid()}-abc"
    dead.mkdir()
    (dead / "half.parquet").write_bytes(b"x")
    live = tmp_path / f".r.tmp-{os.getppid()}-def"
    live.mkdir()
    clean_stale(out)
    assert not dead.exists() and live.exists()


def test_a_second_writer_fails_while_the_first_holds_the_folder(tmp_path):
    out = tmp_path / "r"
    first = ResultFolder(out, command="test")
    with first:
        with pytest.raises(BadInputError) as err, ResultFolder(out, command="test"):
            pass
        assert str(err.value) == f"{out}: is being written by another workbench process (pid {os.getpid()})"
    assert is_result_folder(out)


def test_a_dead_writers_claim_does_not_block(tmp_path):
    (tmp_path / ".r.lock").write_text(str(_dead_pid()))
    _write(tmp_path / "r")
    assert is_result_folder(tmp_path / "r") and not (tmp_path / ".r.lock").exists()


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "workbench", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=300)


def test_inspect_with_out_on_its_input_folder_deletes_nothing(tmp_path):
    runs = tmp_path / "runs"
    runs.mkdir()
    (runs / SAMPLE.name).write_bytes(SAMPLE.read_bytes())
    before = _snapshot(runs)
    done = _cli("bench", "inspect", str(runs), "--out", str(runs), "--overwrite", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == (f"error: {runs}: contains the input {str(runs / SAMPLE.name)!r}; name another "
                                   "folder to write")
    assert _snapshot(runs) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"]


def test_inspect_into_a_folder_of_documents_or_onto_a_file_is_refused(tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "notes.txt").write_text("important")
    file = tmp_path / "existing.txt"
    file.write_text("also important")
    for target, what in ((docs, "exists and is not a result folder of the workbench; refusing to touch it"),
                         (file, "exists and is not a folder; refusing to replace it")):
        done = _cli("bench", "inspect", str(SAMPLE), "--out", str(target), cwd=tmp_path)
        assert (done.returncode, done.stderr.strip()) == (2, f"error: {target}: {what}")
    assert _snapshot(docs) == {"notes.txt": b"important"} and file.read_text() == "also important"
    done = _cli("bench", "inspect", str(SAMPLE), "--out", ".", cwd=docs)
    assert done.returncode == 2 and "is the working folder" in done.stderr


def test_inspect_rewrites_its_own_folder_with_overwrite(tmp_path):
    out = tmp_path / "inspect"
    assert _cli("bench", "inspect", str(SAMPLE), "--out", str(out), cwd=tmp_path).returncode == 0
    again = _cli("bench", "inspect", str(SAMPLE), "--out", str(out), cwd=tmp_path)
    assert again.returncode == 2 and "holds an earlier result" in again.stderr
    assert _cli("bench", "inspect", str(SAMPLE), "--out", str(out), "--overwrite", cwd=tmp_path).returncode == 0


def _rig_csv(folder: Path, metadata: str) -> Path:
    path = folder / "rig.csv"
    rows = "\n".join(f"{k * 0.001},0,0,0,100,100,200,5,0,0,0,40" for k in range(50))
    path.write_text(f"{metadata}time [s],position_command [mm],rod_position [mm],spool_position [mm],p1 [bar],"
                    "p2 [bar],supply_pressure [bar],return_pressure [bar],coil_current_1 [mA],coil_current_2 [mA],"
                    f"mode_valve_position [mm],oil_temperature [degC]\n{rows}\n")
    return path


@pytest.mark.parametrize("metadata, warned", [("", True), ('# nominal_supply_pressure = "210 bar"\n', False)])
def test_a_defaulted_supply_pressure_is_a_recorded_warning(tmp_path, metadata, warned):
    from bench_data.inspection import inspect_to_folder

    path = _rig_csv(tmp_path, metadata)
    [report] = inspect_to_folder([path], tmp_path / "inspect")
    expected = [f"{path}: metadata field nominal_supply_pressure missing; assumed 345 bar"] if warned else []
    assert list(report.warnings) == expected
    assert json.loads((tmp_path / "inspect" / MANIFEST).read_text())["warnings"] == expected


def test_a_full_disk_is_one_line_exit_1_and_leaves_nothing(tmp_path):
    with mounted_tmpfs(tmp_path / "small", "size=64k") as mount:
        out = mount / "sim"
        done = _cli("simulate", "--scenario", "step", "--duration", "0.2 s", "--out", str(out), cwd=tmp_path)
        assert done.returncode == 1
        assert done.stderr.strip().splitlines()[-1] == (
            f"error: {out}: cannot write the result folder (the disk is full); nothing was written")
        assert "Traceback" not in done.stderr
        assert list(mount.iterdir()) == []


def test_a_read_only_disk_is_one_line_exit_1(tmp_path):
    with mounted_tmpfs(tmp_path / "ro", "size=1m,ro") as mount:
        done = _cli("bench", "inspect", str(SAMPLE), "--out", str(mount / "inspect"), cwd=tmp_path)
        assert (done.returncode, done.stderr.strip().splitlines()[-1]) == (
            1, f"error: {mount / 'inspect'}: cannot write the result folder (the disk is read-only); nothing was "
               "written")
