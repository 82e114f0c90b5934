"""Reading result folders, paths into summaries, and requirements evaluated against them.

The stand-in folders of `tests/report_examples.py` are written through the real
`ResultFolder`, following reports/SCHEMAS.md (the contract those commands are held to).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from report_examples import CREATED, make_fit, make_linearize

from bench_data.errors import BadInputError
from reports.folders import load_folder, load_folders
from reports.paths import MISSING_VALUE, parse_path, resolve
from reports.requirements import evaluate, load_requirements


@pytest.fixture(autouse=True)
def _fixed_created(monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", CREATED)




# ------------------------------------------------------------------------------------------------ tests


def test_a_folder_reads_back_its_manifest_and_summary(tmp_path):
    folder = load_folder(make_linearize(tmp_path / "lin"))
    assert folder.kind == "linearize"
    assert folder.summary["Kq"] == 1.9
    assert folder.manifest["created"] == "2026-01-01T00:00:00+00:00"
    assert folder.figure("bode").suffix == ".svg"


@pytest.mark.parametrize("damage, message", [
    (lambda d: (d / "manifest.json").unlink(), "manifest.json: missing (not a result folder?)"),
    (lambda d: (d / "summary.json").unlink(), "summary.json: missing (not a result folder?)"),
    (lambda d: (d / "manifest.json").write_text('{"kind": '),
     "manifest.json: malformed JSON at line 1 column 10: Expecting value"),
    (lambda d: (d / "manifest.json").write_text("[1, 2]"), "manifest.json: expected a JSON object, found list"),
    (lambda d: _edit(d / "manifest.json", lambda m: m.pop("kind")), "manifest.json: key 'kind' missing"),
    (lambda d: _edit(d / "manifest.json", lambda m: m.update(software="x")),
     "manifest.json: key 'software' must be object"),
    (lambda d: _edit(d / "summary.json", lambda m: m.update(kind="fit")),
     "summary.json: kind 'fit' does not match the manifest's 'linearize'"),
])
def test_a_damaged_folder_is_one_clear_error(tmp_path, damage, message):
    folder = make_linearize(tmp_path / "lin", figures=False)
    damage(folder)
    with pytest.raises(BadInputError) as err:
        load_folder(folder)
    assert str(err.value) == f"{folder}/{message}"


def _edit(path: Path, change) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def test_no_folder_and_the_same_folder_twice_are_errors(tmp_path):
    with pytest.raises(BadInputError, match="^RESULT_DIR: no result folder given$"):
        load_folders([])
    lin = make_linearize(tmp_path / "lin", figures=False)
    with pytest.raises(BadInputError, match="lin: given twice$"):
        load_folders([lin, lin])
    with pytest.raises(BadInputError, match="nope: no such result folder$"):
        load_folders([tmp_path / "nope"])


def test_paths_select_items_and_siblings():
    summary = {"parameters": [{"name": "a", "estimate": 1.0, "identifiable": True, "lo": 0.5},
                              {"name": "b", "estimate": 2.0, "identifiable": False}],
               "validation": [{"run": "T1", "fit": {"rod_position": 96.0}}, {"run": "T2", "fit": {}}]}
    hits = resolve(parse_path("fit:parameters[identifiable=true].estimate", "r"), [("f", summary)])
    assert [(h.label, h.value, h.parent["lo"]) for h in hits] == [("a", 1.0, 0.5)]
    hits = resolve(parse_path("fit:validation[*].fit.rod_position", "r"), [("f", summary)])
    assert [(h.label, h.value) for h in hits] == [("T1", 96.0), ("T2", MISSING_VALUE)]
    assert resolve(parse_path("fit:parameters[-1].name", "r"), [("f", summary)])[0].value == "b"
    assert resolve(parse_path("fit:sweep[*].Kp", "r"), [("f", summary)]) == []  # no list: no items
    assert resolve(parse_path("fit:Kp", "r"), [("f", summary)])[0].value is MISSING_VALUE


@pytest.mark.parametrize("text, message", [
    ("validation[*]", "r: source 'validation[*]' must start with a result kind, e.g. 'fit:'"),
    ("fit:validation[?].x", "r: source 'fit:validation[?].x': bad selector '[?]'"),
    ("fit:a..b", "r: source 'fit:a..b': bad key ''"),
])
def test_bad_paths_are_named(text, message):
    with pytest.raises(BadInputError) as err:
        parse_path(text, "r")
    assert str(err.value) == message


def _results(tmp_path, folders, toml: str | None = None):
    path = None
    if toml is not None:
        path = tmp_path / "req.toml"
        path.write_text(toml)
    req = load_requirements(path) if path else load_requirements()
    return {r.id: r for r in evaluate(req, [load_folder(f) for f in folders])}


def test_default_requirements_pass_fail_and_open(tmp_path):
    fit = make_fit(tmp_path / "fit", fail=("bound",), figures=False)
    lin = make_linearize(tmp_path / "lin", phase_margin=44.0, figures=False)
    res = _results(tmp_path, [fit, lin])
    assert res["BEN-001"].verdict == "OPEN" and res["BEN-001"].note == "no 'bench-inspect' result folder given"
    assert res["CAL-001"].verdict == "PASS"
    assert res["CAL-001"].value == "96.60 % (T04-load60)" and res["CAL-001"].margin == "+1.60 %"
    cal3 = res["CAL-003"]  # viscous friction on its upper bound (nominal + 2 tolerance half bands)
    assert cal3.verdict == "FAIL"
    assert cal3.value == "30000 N*s/m (viscous_friction)" and cal3.margin == "+0 % of half band"
    assert cal3.limit == "strictly inside (10000, 30000) N*s/m"
    assert cal3.note == "worst of 6 values; failing: viscous_friction"
    # The minimum phase margin over the operating point and the sweep (44 - 3 = 41 deg) fails 45 deg.
    assert res["LIN-001"].verdict == "FAIL" and res["LIN-001"].value == "41.00 deg (sweep point 4)"
    assert res["LIN-002"].verdict == "PASS" and res["LIN-002"].value == "13.00 dB (sweep point 4)"
    assert res["LIN-002"].uncertainty == "± 0.800 dB (95 %)"
    assert res["CAL-003"].evidence == "from fit folder fit"


@pytest.mark.parametrize("failure, ident, value, margin", [
    ("bound", "CAL-003", "30000 N*s/m (viscous_friction)", "+0 % of half band"),
    # bulk modulus 95 % half-width 0.6 of its tolerance half band: 60 % of the band, limit 50 %
    ("width", "CAL-004", "60.00 % (bulk_modulus)", "−10.0 %"),
    ("holdout", "CAL-001", "93.40 % (T04-load60)", "−1.60 %"),
    # 3.30 against 3.03 L/min; U = sqrt(0.05^2 + (0.02 * 3.03)^2) = 0.0786 L/min; margin U - |diff| = -0.191
    ("leakage", "CAL-005", "3.300 L/min (T05-leak)", "−0.191 L/min"),
])
def test_each_calibration_requirement_fails_on_a_folder_made_to_fail_it(tmp_path, failure, ident, value, margin):
    lin = make_linearize(tmp_path / "lin", figures=False)
    good = _results(tmp_path, [make_fit(tmp_path / "good", figures=False), lin])
    assert {k: r.verdict for k, r in good.items() if k.startswith("CAL")} == dict.fromkeys(
        ("CAL-001", "CAL-002", "CAL-003", "CAL-004", "CAL-005"), "PASS")
    bad = _results(tmp_path, [make_fit(tmp_path / "bad", fail=(failure,), figures=False), lin])
    assert {k for k, r in bad.items() if r.verdict == "FAIL"} == {ident}
    assert (bad[ident].value, bad[ident].margin) == (value, margin)


def test_strictly_inside_the_bounds_means_more_than_1e_6_relative_from_them(tmp_path):
    fit = make_fit(tmp_path / "fit", figures=False)
    summary = json.loads((fit / "summary.json").read_text())
    toml = ('[[requirement]]\nid = "IN"\ntext = "t"\nsource = "fit:parameters[determination=determined].estimate"'
            '\ncompare = "inside"\nband = ["bound_low", "bound_high"]\n')
    verdicts = []
    for offset in (1e-3, 1e-7):  # relative to the upper bound of viscous friction (30000 N s/m)
        for p in summary["parameters"]:
            if p["name"] == "viscous_friction":
                p["estimate"] = p["bound_high"] * (1 - offset)
        (fit / "summary.json").write_text(json.dumps(summary))
        verdicts.append(_results(tmp_path, [fit], toml)["IN"].verdict)
    assert verdicts == ["PASS", "FAIL"]


def test_a_parameter_the_runs_do_not_determine_is_not_held_to_the_calibration_requirements(tmp_path):
    """Our choice: CAL-003/004 apply to determined parameters; a not-determined one is a deviation instead."""
    fit = make_fit(tmp_path / "fit", figures=False)
    summary = json.loads((fit / "summary.json").read_text())
    air = next(p for p in summary["parameters"] if p["name"] == "air_fraction")
    assert air["determination"] == "not determined"
    air["estimate"] = air["bound_high"]  # at its bound, interval wider than its band
    (fit / "summary.json").write_text(json.dumps(summary))
    res = _results(tmp_path, [fit])
    assert res["CAL-003"].verdict == "PASS" and res["CAL-004"].verdict == "PASS"
    air["determination"] = "determined"
    (fit / "summary.json").write_text(json.dumps(summary))
    res = _results(tmp_path, [fit])
    assert res["CAL-003"].verdict == "FAIL" and res["CAL-003"].value == "0.01300 1 (air_fraction)"
    assert res["CAL-004"].verdict == "FAIL"


@pytest.mark.parametrize("phase_margin, verdict, note", [
    (58.3, "PASS", "min of 5 values"),
    # minimum 46 deg: 1 deg above 45 deg, inside its U95 of 2.1 deg (and so is 47 deg at the point before)
    (49.0, "FLAGGED", "min of 5 values; margin inside its uncertainty: sweep point 3, sweep point 4"),
    # minimum 44 deg: below the limit, whatever its uncertainty
    (47.0, "FAIL", "min of 5 values; failing: sweep point 4; margin inside its uncertainty: the value, sweep "
                   "point 1, sweep point 2, sweep point 3"),
])
def test_a_margin_inside_its_uncertainty_is_flagged_not_passed(tmp_path, phase_margin, verdict, note):
    lin = make_linearize(tmp_path / "lin", phase_margin=phase_margin, figures=False)
    res = _results(tmp_path, [lin])["LIN-001"]
    assert (res.verdict, res.note, res.uncertainty) == (verdict, note, "± 2.10 deg (95 %)")


def test_the_context_verdict_ranks_fail_open_flagged_pass(tmp_path):
    from reports.build import _assemble

    toml = load_requirements().path.read_text()
    lin_only = "\n[[requirement]]" + "\n[[requirement]]".join(
        part for part in toml.split("\n[[requirement]]")[1:] if 'id = "LIN-' in part)
    req = tmp_path / "lin.toml"
    req.write_text(lin_only)
    verdicts = [_assemble([make_linearize(tmp_path / f"lin{pm}", phase_margin=pm, figures=False)], req, None)[0]
                .verdict() for pm in (58.3, 49.0, 47.0)]
    assert verdicts == ["PASS", "FLAGGED", "FAIL"]


def test_an_infinite_margin_passes_and_a_missing_value_leaves_a_requirement_open(tmp_path):
    lin = make_linearize(tmp_path / "lin", gain_inf=True, figures=False)
    res = _results(tmp_path, [lin], """
[[requirement]]
id = "GM"
text = "gain margin"
source = "linearize:margins.gain_db"
compare = ">="
limit = 6.0
[[requirement]]
id = "BW"
text = "bandwidth"
source = "linearize:margins.bandwidth_rad_s"
compare = ">="
limit = 20.0
""")
    assert res["GM"].verdict == "PASS" and res["GM"].value == "∞" and res["GM"].margin == "+∞"
    assert res["BW"].verdict == "OPEN" and res["BW"].value == "—"


def test_missing_values_settle_only_what_they_cannot_change(tmp_path):
    """min >= L with a value missing: a failure stands, a pass stays open; min <= L the other way round."""
    fit = make_fit(tmp_path / "fit", low_fit=True, figures=False)  # T04-load60 rod position 93.4 %
    summary = json.loads((fit / "summary.json").read_text())
    summary["validation"].append({"run": "T09", "fit": {}})
    (fit / "summary.json").write_text(json.dumps(summary))
    toml = "\n".join(
        f'[[requirement]]\nid = "{ident}"\ntext = "t"\nsource = "fit:validation[*].fit.rod_position"\n'
        f'aggregate = "min"\ncompare = "{cmp}"\nlimit = {limit}\n'
        for ident, cmp, limit in (("GE-FAIL", ">=", 95), ("GE-OPEN", ">=", 90), ("LE-PASS", "<=", 94),
                                  ("LE-OPEN", "<=", 90))
    )
    res = _results(tmp_path, [fit], toml)
    assert {k: r.verdict for k, r in res.items()} == {"GE-FAIL": "FAIL", "GE-OPEN": "OPEN", "LE-PASS": "PASS",
                                                      "LE-OPEN": "OPEN"}
    assert res["GE-OPEN"].note == "1 of 3 values not present; min of 3 values"


@pytest.mark.parametrize("toml, message", [
    ("[[requirement]\n", "not valid TOML (line "),
    ("", "no [[requirement]] defined"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = "=>"\nlimit = 1\n',
     "requirement 'X' key 'compare': Input should be '>=', '>', '<=', '<', '==', 'within', 'inside' or 'agrees'"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = "agrees"\nreference = "b"\n',
     "requirement 'X': 'agrees' needs reference = field and uncertainty = [field(s) of ± U]"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = "<="\nlimit = 1\ninterval = ["a", "b"]\n',
     "requirement 'X': interval = [low_field, high_field] needs band = [low_field, high_field]"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = ">="\nlimit = 1\ncolour = 2\n',
     "requirement 'X' key 'colour': Extra inputs are not permitted"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = "within"\n',
     "requirement 'X': 'within' needs limit = [low, high] or band = [low_field, high_field]"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "a.b"\ncompare = ">="\nlimit = 1\n',
     "requirement 'X': source 'a.b' must start with a result kind, e.g. 'fit:'"),
    ('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = ">="\nlimit = 1\n' * 2,
     "requirement id 'X' defined twice"),
])
def test_a_bad_requirements_file_is_one_clear_error(tmp_path, toml, message):
    path = tmp_path / "req.toml"
    path.write_text(toml)
    with pytest.raises(BadInputError) as err:
        load_requirements(path)
    assert str(err.value).startswith(f"{path}: {message}")
    assert "\n" not in str(err.value)


def test_the_shipped_default_requirements_load():
    req = load_requirements()
    assert [s.id for s in req.specs if not s.only_if_given] == ["BEN-001", "CAL-001", "CAL-002", "CAL-003",
                                                                "CAL-004", "CAL-005", "LIN-001", "LIN-002"]
    assert [s.id for s in req.specs if s.only_if_given] == [f"PHM-00{i}" for i in range(1, 9)]
    assert math.isclose(req.specs[1].limit, 95.0)


def test_numbers_are_shown_in_engineering_units_with_fixed_digits():
    from reports.units import as_number, fmt, fmt_percent, fmt_si

    assert fmt_si(3.45e7, "Pa") == "345.0 bar" and fmt_si(313.15, "K") == "40.00 degC"
    assert fmt_si(5.05e-5, "m^3/s", 3) == "3.03 L/min" and fmt_si(-0.0098, "m") == "−9.800 mm"
    assert fmt(1.2e-13) == "1.200e−13" and fmt(7.79e12) == "7.790e12" and fmt(20000) == "20000"
    assert fmt_percent(0.925) == "92.5 %" and fmt_percent(0.3) == "30 %" and fmt_percent(1.0) == "100 %"
    assert fmt(None) == "—" and fmt(float("nan")) == "—" and fmt("inf") == "∞" and fmt(True) == "yes"
    assert as_number("-inf") == -math.inf and as_number(float("nan")) is None and as_number("3") is None


def _small_folder(out: Path) -> Path:
    from bench_data.results import ResultFolder

    with ResultFolder(out, command="doe run", kind="doe") as rf:
        rf.write_summary({"points": 2})
        rf.file("points.csv").write_text("a\n1\n2\n")
    return out


def test_an_amended_folder_verifies_and_records_the_step(tmp_path, monkeypatch):
    from bench_data.results import amend_result_folder
    from reports.evidence import verify_folder

    monkeypatch.setenv("SOURCE_DATE_EPOCH", CREATED)
    folder = _small_folder(tmp_path / "doe")
    before = json.loads((folder / "manifest.json").read_text())

    def write(path: Path) -> None:
        (path / "result.txt").write_text("effect 4\n")

    manifest = amend_result_folder(folder, "analysis", write, command="doe analyze", config={"responses": ["y"]})
    assert (folder / "analysis" / "result.txt").read_text() == "effect 4\n"
    assert set(manifest["files"]) == {*before["files"], "analysis/result.txt"}
    version = before["software"]["workbench"]
    assert manifest["amendments"] == [{"command": "doe analyze", "config": {"responses": ["y"]},
                                       "created": "2026-01-01T00:00:00+00:00", "workbench": version,
                                       "files": ["analysis/result.txt"]}]
    assert {k: v for k, v in manifest.items() if k not in ("files", "amendments", "manifest_sha256")} == \
        {k: v for k, v in before.items() if k not in ("files", "manifest_sha256")}
    assert verify_folder(load_folder(folder)) == ()
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]  # no temporary folder left

    def broken(path: Path) -> None:
        (path / "half.txt").write_text("x")
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError, match="interrupted"):
        amend_result_folder(folder, "analysis", broken, command="doe analyze")
    assert json.loads((folder / "manifest.json").read_text()) == manifest  # left as it was
    assert sorted(p.name for p in (folder / "analysis").iterdir()) == ["result.txt"]
    assert verify_folder(load_folder(folder)) == ()


def test_a_folder_that_does_not_verify_is_not_amended(tmp_path):
    from bench_data.results import amend_result_folder

    def write(path: Path) -> None:
        (path / "result.txt").write_text("x")

    folder = _small_folder(tmp_path / "a")
    (folder / "points.csv").write_text("a\n1\n3\n")
    with pytest.raises(BadInputError, match=r"points\.csv: does not match its SHA-256 in the manifest \(modified "
                                            r"after the folder was written\); the folder is not amended$"):
        amend_result_folder(folder, "analysis", write, command="doe analyze")
    folder = _small_folder(tmp_path / "b")
    (folder / "extra.png").write_bytes(b"\x89PNG")
    with pytest.raises(BadInputError, match=r"extra\.png: not listed in the manifest \(added after the folder was "
                                            r"written\); the folder is not amended$"):
        amend_result_folder(folder, "analysis", write, command="doe analyze")
    folder = _small_folder(tmp_path / "c")
    manifest = json.loads((folder / "manifest.json").read_text())
    (folder / "manifest.json").write_text(json.dumps({**manifest, "command": "doe run --other"}))
    with pytest.raises(BadInputError, match=r"manifest\.json: content does not match its recorded SHA-256"):
        amend_result_folder(folder, "analysis", write, command="doe analyze")
    plain = tmp_path / "plain"
    plain.mkdir()
    with pytest.raises(BadInputError, match=r"plain: is not a result folder the workbench wrote \(no manifest\)$"):
        amend_result_folder(plain, "analysis", write, command="doe analyze")
    with pytest.raises(BadInputError, match=r"^\.\./x: must be a plain subfolder name$"):
        amend_result_folder(_small_folder(tmp_path / "d"), "../x", write, command="doe analyze")
    assert not any((tmp_path / n / "analysis").exists() for n in "abcd")


def test_the_operating_point_names_the_leakage_to_a_hundredth_of_a_litre_per_minute(tmp_path):
    """A trim at "no leakage" leaks 4.4e-12 m^3/s through the minimum seal gap: shown as 0 L/min, not 2.66e-7."""
    from bench_data.results import ResultFolder
    from reports.sections.linear import operating_point_text

    for name, leak, shown in (("a", 4.431624824023003e-12, "0 L/min"), ("b", 3.03 / 6e4, "3.03 L/min")):
        with ResultFolder(tmp_path / name, command="linearize") as rf:
            rf.write_summary({"operating_point": {"supply_pressure": 345e5, "load_fraction": 0.3, "leakage": leak,
                                                  "oil_temperature": 313.15}})
        assert operating_point_text(load_folder(tmp_path / name)) == \
            f"345 bar, 30 % load, {shown} leakage, 40.0 degC"
