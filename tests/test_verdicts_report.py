"""Report verdicts that flip (issue 23, item 2): every requirement kind passing, failing and at its limit, and
the overall verdict PASS, FAIL and OPEN, from result folders written through the real `ResultFolder`.

The bench-inspect folder is the real inspection of the shipped sample runs; the fit and linearize folders are the
schema examples of `tests/report_examples.py` (written by `ResultFolder`, like the commands' own). The
requirements are written here, generically over the comparison kinds of `reports.requirements` (`==`, `>=`,
`>`, `<=`, `<`, `within` by limit and by band; aggregates min, max and all), so the tests do not depend on the
wording of the shipped default set. Every expected verdict is read off the example numbers by hand: held-out rod
position fits 97.8 % and 96.6 % (93.4 % with `low_fit`), differential-pressure fits 93.1 % and 91.7 %, phase
margins 58.3 deg falling by 1 deg per sweep point (4 points), gain margins 14.2 dB falling by 0.4 dB.
"""

from __future__ import annotations

import datetime as dt

import pytest
from report_examples import CREATED, make_bench_inspect, make_fit, make_linearize

from reports import build_report
from reports.context import Context, ReportMeta
from reports.folders import load_folder
from reports.requirements import evaluate, load_requirements


def _req(ident: str, source: str, compare: str, limit=None, aggregate: str | None = None,
         band: tuple[str, str] | None = None) -> str:
    lines = [f'[[requirement]]\nid = "{ident}"\ntext = "{ident}"\nsource = "{source}"\ncompare = "{compare}"']
    if limit is not None:
        lines.append(f"limit = {str(limit).lower() if isinstance(limit, bool) else limit}")
    if aggregate:
        lines.append(f'aggregate = "{aggregate}"')
    if band:
        lines.append(f'band = ["{band[0]}", "{band[1]}"]')
    return "\n".join(lines) + "\n"


ROD = "fit:validation[*].fit.rod_position"
DP = "fit:validation[*].fit.delta_p"
PHASE = "linearize:sweep[*].margins.phase_deg"
GAIN = "linearize:sweep[*].margins.gain_db"

#: One requirement of every kind, each passing on the example folders (hand margins in the comments).
ALL_PASS = "".join([
    _req("EQ", "bench-inspect:runs[*].valid", "==", True),  # every shipped sample run is valid
    _req("GE-MIN", ROD, ">=", 95.0, "min"),  # min 96.6 >= 95
    _req("GT-MIN", DP, ">", 90.0, "min"),  # min 91.7 > 90
    _req("LE-MAX", PHASE, "<=", 60.0, "max"),  # max 58.3 <= 60
    _req("LT-ALL", GAIN, "<", 15.0),  # all of 14.2 .. 13.0 < 15
    _req("WITHIN-LIMIT", PHASE, "within", [45.0, 60.0]),  # 55.3 .. 58.3 in [45, 60]
    _req("WITHIN-BAND", "fit:parameters[determination=determined].estimate", "within",
         band=("tolerance_low", "tolerance_high")),  # every determined estimate inside its tolerance band
])


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("verdict-folders")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", CREATED)
        return {
            "inspect": make_bench_inspect(root / "inspect"),
            "fit": make_fit(root / "fit", figures=False),
            "fit_low": make_fit(root / "fit_low", low_fit=True, figures=False),
            "fit_out": make_fit(root / "fit_out", param_out_of_band=True, figures=False),
            "lin": make_linearize(root / "lin", figures=False),
        }


def _evaluate(tmp_path, toml: str, dirs):
    path = tmp_path / "requirements.toml"
    path.write_text(toml, encoding="utf-8")
    req = load_requirements(path)
    loaded = tuple(load_folder(d) for d in dirs)
    results = evaluate(req, loaded)
    ctx = Context(folders=loaded, meta=ReportMeta(), requirements=results, requirement_set=req,
                  date=dt.date(2026, 1, 1))
    return {r.id: r.verdict for r in results}, ctx.verdict()


def test_an_all_pass_report_is_pass_and_one_changed_number_makes_it_fail(folders, tmp_path):
    dirs = [folders["inspect"], folders["fit"], folders["lin"]]
    verdicts, overall = _evaluate(tmp_path, ALL_PASS, dirs)
    assert set(verdicts.values()) == {"PASS"} and len(verdicts) == 7
    assert overall == "PASS"
    # the same folders except one number: the second held-out run's rod-position fit 96.6 -> 93.4 %
    verdicts, overall = _evaluate(tmp_path, ALL_PASS, [folders["inspect"], folders["fit_low"], folders["lin"]])
    assert verdicts["GE-MIN"] == "FAIL" and overall == "FAIL"
    assert [k for k, v in verdicts.items() if v != "PASS"] == ["GE-MIN"]


def test_the_rendered_report_of_an_all_pass_set_says_pass(folders, tmp_path):
    """End to end through `build_report` (the PDF the user signs): PASS, 7 passed, none failed or open."""
    req = tmp_path / "requirements.toml"
    req.write_text(ALL_PASS, encoding="utf-8")
    summary = build_report([folders["inspect"], folders["fit"], folders["lin"]], tmp_path / "r.pdf",
                           requirements=req)
    assert (summary.verdict, summary.passed, summary.failed, summary.open) == ("PASS", 7, 0, 0)


def test_a_missing_folder_leaves_the_overall_verdict_open_and_a_failure_outranks_it(folders, tmp_path):
    verdicts, overall = _evaluate(tmp_path, ALL_PASS, [folders["fit"], folders["lin"]])  # no bench-inspect
    assert verdicts["EQ"] == "OPEN" and overall == "OPEN"
    _, overall = _evaluate(tmp_path, ALL_PASS, [folders["fit_low"], folders["lin"]])
    assert overall == "FAIL"


#: Values exactly at their limits (96.6 % is the minimum rod-position fit, 58.3 deg the maximum phase margin,
#: 55.3 deg the minimum): the inclusive comparisons pass, the strict ones fail.
AT_LIMIT = "".join([
    _req("GE-AT", ROD, ">=", 96.6, "min"),
    _req("GT-AT", ROD, ">", 96.6, "min"),
    _req("LE-AT", PHASE, "<=", 58.3, "max"),
    _req("LT-AT", PHASE, "<", 58.3, "max"),
    _req("WITHIN-AT", PHASE, "within", [55.3, 58.3]),
    _req("EQ-AT", "linearize:margins.phase_deg", "==", 58.3),
])


def test_values_exactly_at_a_limit(folders, tmp_path):
    verdicts, overall = _evaluate(tmp_path, AT_LIMIT, [folders["fit"], folders["lin"]])
    assert verdicts == {"GE-AT": "PASS", "GT-AT": "FAIL", "LE-AT": "PASS", "LT-AT": "FAIL", "WITHIN-AT": "PASS",
                        "EQ-AT": "PASS"}
    assert overall == "FAIL"


#: Every kind failing once, by a limit just past the hand value.
ALL_FAIL = "".join([
    _req("EQ", "linearize:margins.phase_deg", "==", 58.4),
    _req("GE-MIN", ROD, ">=", 96.7, "min"),
    _req("GE-MAX", ROD, ">=", 97.9, "max"),  # the best run is not good enough either
    _req("GT-ALL", DP, ">", 92.0),  # 91.7 is not
    _req("LE-MAX", PHASE, "<=", 58.2, "max"),
    _req("LT-MIN", GAIN, "<", 13.0, "min"),  # min 13.0 is not < 13.0
    _req("WITHIN-LOW", PHASE, "within", [55.4, 60.0]),  # 55.3 below the band
    _req("WITHIN-HIGH", PHASE, "within", [40.0, 58.2]),  # 58.3 above it
])


def test_each_requirement_kind_fails(folders, tmp_path):
    verdicts, overall = _evaluate(tmp_path, ALL_FAIL, [folders["fit"], folders["lin"]])
    assert verdicts == {k: "FAIL" for k in ("EQ", "GE-MIN", "GE-MAX", "GT-ALL", "LE-MAX", "LT-MIN", "WITHIN-LOW",
                                            "WITHIN-HIGH")}
    assert overall == "FAIL"


def test_a_band_requirement_fails_when_one_estimate_leaves_its_tolerance(folders, tmp_path):
    """The fit with viscous friction at nominal + 1.4 half-bands (report_examples.make_fit)."""
    band = _req("WITHIN-BAND", "fit:parameters[determination=determined].estimate", "within",
                band=("tolerance_low", "tolerance_high"))
    assert _evaluate(tmp_path, band, [folders["fit"]]) == ({"WITHIN-BAND": "PASS"}, "PASS")
    assert _evaluate(tmp_path, band, [folders["fit_out"]]) == ({"WITHIN-BAND": "FAIL"}, "FAIL")


def test_a_bench_run_that_fails_validation_fails_the_equality_requirement(folders, tmp_path):
    """The real inspection of the samples plus one unreadable file: `valid` is false for that run."""
    broken = tmp_path / "broken.csv"
    broken.write_text("time,rod_position\n", encoding="utf-8")
    from report_examples import sample_files

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", CREATED)
        inspect = make_bench_inspect(tmp_path / "inspect", sample_files() + [broken])
    eq = _req("EQ", "bench-inspect:runs[*].valid", "==", True)
    assert _evaluate(tmp_path, eq, [folders["inspect"]]) == ({"EQ": "PASS"}, "PASS")
    assert _evaluate(tmp_path, eq, [inspect]) == ({"EQ": "FAIL"}, "FAIL")
