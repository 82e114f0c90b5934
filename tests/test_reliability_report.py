"""The report verifies its evidence (issue 15, item 3).

Every file of a result folder and every input its manifest lists is checked against its SHA-256 (and the
manifest against its own digest); a modified, missing or added file is an error naming it, or, with
`allow_modified` / `--allow-modified`, a prominent deviation. Summary values and requirement limits are checked
against reports/SCHEMAS.md before anything is rendered. The folders are written by the real `ResultFolder`.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from report_examples import make_bench_inspect, make_fit, sample_files

from bench_data.checksums import SELF_DIGEST_KEY, manifest_digest
from bench_data.errors import BadInputError
from bench_data.results import folder_files
from reports import build_document

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "workbench", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)


def resign(folder: Path, edit=None) -> None:
    """Edit the manifest (or not) and record the folder's files and the digest again (a consistent forgery)."""
    manifest = json.loads((folder / "manifest.json").read_text())
    if edit:
        edit(manifest)
    manifest["files"] = folder_files(folder)
    manifest[SELF_DIGEST_KEY] = manifest_digest(manifest)
    (folder / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")


def _flip_one_byte(path: Path) -> None:
    """Change one byte; in a JSON file, a digit (one more) past the middle, so it stays valid JSON and only the
    checksum can tell."""
    data = bytearray(path.read_bytes())
    at = len(data) // 2
    if path.suffix == ".json":
        at = next(i for i in range(at, len(data)) if 0x31 <= data[i] <= 0x38)
        data[at] += 1
    else:
        data[at] ^= 0x01
    path.write_bytes(bytes(data))


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    root = tmp_path_factory.mktemp("pristine")
    return make_fit(root / "fit"), make_bench_inspect(root / "inspect")


@pytest.fixture()
def folders(pristine, tmp_path):
    return tuple(Path(shutil.copytree(f, tmp_path / f.name)) for f in pristine)


def test_untouched_folders_verify(folders):
    doc = build_document(list(folders))
    sheet = next(s for s in doc.sections if s.kind == "summary_sheet")
    rows = dict(sheet.blocks[1].rows)
    assert rows["Evidence (SHA-256 of every file and input)"] == "verified"


@pytest.mark.parametrize("which, name", [(0, "manifest.json"), (0, "summary.json"), (0, "solver.log"),
                                         (0, "correlation.parquet"), (1, "summary.json")])
def test_one_edited_byte_in_any_file_is_refused_naming_it(folders, which, name):
    folder = folders[which]
    _flip_one_byte(folder / name)
    with pytest.raises(BadInputError) as err:
        build_document(list(folders))
    assert str(err.value).startswith(f"{folder}/{name}: ")
    assert ("does not match its SHA-256 in the manifest" in str(err.value)
            or "content does not match its recorded SHA-256" in str(err.value))


def test_every_file_of_a_real_folder_is_covered(pristine, tmp_path):
    """Each file of the fit folder, edited by one byte in turn, is refused (the manifest lists them all)."""
    fit = pristine[0]
    names = [p.relative_to(fit).as_posix() for p in sorted(fit.rglob("*")) if p.is_file()]
    assert {"manifest.json", "summary.json", "solver.log", "correlation.parquet"} <= set(names)
    for name in names:
        copy = Path(shutil.copytree(fit, tmp_path / f"c-{names.index(name)}"))
        _flip_one_byte(copy / name)
        with pytest.raises(BadInputError, match=f"^{copy}/{name}: "):
            build_document([copy])


def test_a_verdict_flipped_by_editing_the_summary_is_refused_on_the_command_line(folders, tmp_path):
    """The issue's case: a one-line edit of summary.json (a failing fit made to pass) is refused, exit 2, one
    line, no PDF; with --allow-modified the document is written and says so on its summary sheet."""
    fit = folders[0]
    summary = json.loads((fit / "summary.json").read_text())
    summary["validation"][1]["fit"]["rod_position"] = 99.9
    (fit / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    done = _run("report", str(fit), "--out", "r.pdf", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"error: {fit}/summary.json: file does not match its SHA-256 in the manifest (modified after the folder "
        "was written); result folder 'fit' refused (not verified)"]
    assert not (tmp_path / "r.pdf").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fit", "inspect"]
    doc = build_document([fit], allow_modified=True)
    sheet = next(s for s in doc.sections if s.kind == "summary_sheet")
    assert sheet.blocks[0].text.startswith("WARNING - UNVERIFIED EVIDENCE: 1 file(s) of the result folder(s) fit")
    assert dict(sheet.blocks[2].rows)["Evidence (SHA-256 of every file and input)"] == \
        "NOT VERIFIED: 1 file(s) modified or missing"
    deviations = next(s for s in doc.sections if s.kind == "deviations").blocks[1]
    assert deviations.rows[0][1:4] == ("UNVERIFIED EVIDENCE", "fit", "summary.json")


def test_allow_modified_on_the_command_line_writes_the_pdf(folders, tmp_path):
    _flip_one_byte(folders[0] / "solver.log")
    done = _run("report", str(folders[0]), "--out", "r.pdf", "--allow-modified", "--json", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "r.pdf").is_file()


def test_a_missing_or_changed_input_is_refused(tmp_path):
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    copies = [Path(shutil.copy(p, inputs / p.name)) for p in sample_files()[:3]]
    folder = make_bench_inspect(tmp_path / "inspect", copies)
    build_document([folder])  # verifies
    copies[1].unlink()
    with pytest.raises(BadInputError) as err:
        build_document([folder])
    assert str(err.value) == (f"{copies[1]}: input file listed in the manifest is missing; result folder "
                              "'inspect' refused (not verified)")
    shutil.copy(copies[0], copies[1])  # present again, other bytes
    with pytest.raises(BadInputError, match="input file does not match its SHA-256 in the manifest"):
        build_document([folder])


def test_an_all_zero_digest_is_refused(folders):
    fit = folders[0]
    resign(fit, lambda m: m["inputs"].update({k: "0" * 64 for k in m["inputs"]}))
    with pytest.raises(BadInputError, match="input file does not match its SHA-256 in the manifest"):
        build_document([fit])


def test_an_added_file_and_an_old_folder_are_refused_unless_allowed(folders):
    fit = folders[0]
    (fit / "extra.svg").write_text("<svg/>")
    with pytest.raises(BadInputError, match=r"extra.svg: not listed in the manifest's 'files'"):
        build_document([fit])
    (fit / "extra.svg").unlink()

    manifest = json.loads((fit / "manifest.json").read_text())
    del manifest["files"]
    manifest[SELF_DIGEST_KEY] = manifest_digest(manifest)
    (fit / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(BadInputError, match="lists none of the folder's own files"):
        build_document([fit])
    doc = build_document([fit], allow_modified=True)
    deviations = next(s for s in doc.sections if s.kind == "deviations").blocks[1]
    assert deviations.rows[0][1:4] == ("UNVERIFIED EVIDENCE", "fit", "manifest.json")


# --- schema checks before rendering ------------------------------------------------------------------------


@pytest.mark.parametrize("edit, message", [
    (lambda s: s["parameters"][0].update(estimate=float("nan")),
     "key 'parameters[0].estimate' is nan, not a finite number (write null for 'not available')"),
    (lambda s: s["parameters"][1].update(estimate="abc"),
     "key 'parameters[1].estimate' must be a number or null, found str 'abc'"),
    (lambda s: s["parameters"][2].update(ci95_low=2.0e9, ci95_high=1.0e9),
     "key 'parameters[2].ci95_low' 2e+09 is above ci95_high 1e+09 (an interval needs low <= high)"),
    (lambda s: s["solver"].update(converged="yes"),
     "key 'solver.converged' must be true or false, found str 'yes'"),
    (lambda s: s.update(validation={"run": 1}), "key 'validation' must be a list, found dict {'run': 1}"),
    (lambda s: s.update(headline=[[[float("inf")]]]), "key 'headline[0][0][0]' is inf, not a finite number"),
])
def test_bad_summary_values_are_refused_naming_folder_and_key(folders, edit, message):
    fit = folders[0]
    summary = json.loads((fit / "summary.json").read_text())
    edit(summary)
    (fit / "summary.json").write_text(json.dumps(summary))  # json writes NaN/Infinity literals
    resign(fit)
    with pytest.raises(BadInputError) as err:
        build_document([fit])
    assert str(err.value).startswith(f"{fit}/summary.json: {message}")


def test_a_deeply_nested_summary_is_one_line(folders, tmp_path):
    fit = folders[0]
    (fit / "summary.json").write_text('{"kind": "fit", "x": ' + "[" * 100000 + "]" * 100000 + "}")
    resign(fit)
    done = _run("report", str(fit), "--out", "r.pdf", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"error: {fit}/summary.json: JSON nested too deeply"]


@pytest.mark.parametrize("limit, message", [
    ('compare = "within"\nlimit = [100, 0]', "limit [100, 0] is not an interval [low, high] with low <= high"),
    ('compare = ">="\nlimit = nan', "limit nan is not a finite number"),
    ('compare = "within"\nlimit = [0, inf]', "limit [0.0, inf] is not a finite number"),
])
def test_bad_requirement_limits_are_refused(folders, tmp_path, limit, message):
    req = tmp_path / "req.toml"
    req.write_text(f'[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\n{limit}\n')
    with pytest.raises(BadInputError) as err:
        build_document([folders[0]], requirements=req)
    assert str(err.value) == f"{req}: requirement 'X': {message}"
    ok = tmp_path / "ok.toml"
    ok.write_text('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = "within"\n'
                  'limit = [0, 100]\n')
    build_document([folders[0]], requirements=ok)


def test_an_emptied_file_list_does_not_hide_the_folders_files(folders):
    fit = folders[0]
    manifest = json.loads((fit / "manifest.json").read_text())
    manifest["files"] = {}
    manifest[SELF_DIGEST_KEY] = manifest_digest(manifest)
    (fit / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(BadInputError, match=r"/correlation.parquet: not listed in the manifest's 'files'"):
        build_document([fit])
