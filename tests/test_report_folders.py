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
    fit = make_fit(tmp_path / "fit", param_out_of_band=True, figures=False)
    lin = make_linearize(tmp_path / "lin", phase_margin=44.0, figures=False)
    res = _results(tmp_path, [fit, lin])
    assert res["BEN-001"].verdict == "OPEN" and res["BEN-001"].note == "no 'bench-inspect' result folder given"
    assert res["CAL-001"].verdict == "PASS"
    assert res["CAL-001"].value == "96.60 % (T04-load60)" and res["CAL-001"].margin == "+1.60 %"
    cal3 = res["CAL-003"]  # viscous friction at nominal + 1.4 half-bands: 40 % of a half band outside
    assert cal3.verdict == "FAIL"
    assert cal3.value.endswith("(viscous_friction)") and cal3.margin == "−40.0 % of half band"
    assert cal3.limit == "[15000, 25000] N s/m"
    # The minimum phase margin over the operating point and the sweep (44 - 3 = 41 deg) fails 45 deg.
    assert res["LIN-001"].verdict == "FAIL" and res["LIN-001"].value == "41.00 deg (sweep[3])"
    assert res["LIN-002"].verdict == "PASS" and res["LIN-002"].value == "13.00 dB (sweep[3])"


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
     "requirement 'X' key 'compare': Input should be '>=', '>', '<=', '<', '==' or 'within'"),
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
                                                                "LIN-001", "LIN-002"]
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
