"""The PHM and DOE sections of the report and the PHM requirements, on real result folders.

The phm-diagnosis and phm-prognosis folders are written by `phm.diagnosis.diagnose_to_folder` and
`phm.prognose.prognose_to_folder` over a synthetic fleet (tests/phm_synthetic.py: known leakage growth, known
fault shifts) written through the real `ResultFolder`; the doe folder by `run_doe_to_folder` on a 2^2 factorial
of a toy task whose effects are known in closed form. Every number checked in the PDF is read back from the
folder's own tables and summary; every PHM requirement is shown passing on one folder and failing on another.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pypdf
import pytest

from bench_data.results import ResultFolder
from reports import build_report
from reports.folders import load_folder
from reports.requirements import evaluate as evaluate_requirements
from reports.requirements import load_requirements
from reports.units import fmt

sys.path.insert(0, str(Path(__file__).resolve().parent))
from phm_synthetic import write_synthetic_fleet  # noqa: E402
from report_examples import CREATED  # noqa: E402

SMALL = {"actuators": 4, "wear_flights": 55, "windows": 6}
FAST = {"n_particles": 1000, "n_trajectories": 300}
PHM_IDS = [f"PHM-00{i}" for i in range(1, 9)]


def fleet_folder(out: Path, rng: np.random.Generator, **kwargs) -> Path:
    """The synthetic fleet's tables and summary written as a workbench result folder of kind phm-fleet."""
    raw = write_synthetic_fleet(out.parent / f".raw-{out.name}", rng, **{**SMALL, **kwargs})
    summary = {k: v for k, v in pd.read_json(raw / "summary.json", typ="series").items() if k != "kind"}
    summary["flight_hours_per_actuator"] = 400.0
    with ResultFolder(out, command="phm fleet", config={"synthetic": True}, kind="phm-fleet") as rf:
        for name in ("features", "flights", "truth"):
            table = pd.read_parquet(raw / f"{name}.parquet")
            rf.write_table(name, {c: table[c].to_numpy() for c in table.columns})
        rf.write_summary(summary)
    return out


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    from phm.diagnosis import diagnose_to_folder
    from phm.prognose import prognose_to_folder

    root = tmp_path_factory.mktemp("phm-report")
    mp = pytest.MonkeyPatch()
    mp.setenv("SOURCE_DATE_EPOCH", CREATED)
    fleet = fleet_folder(root / "fleet", np.random.default_rng(17))
    diagnosis = root / "diagnose"
    diagnose_to_folder(fleet, diagnosis)
    prognosis = root / "prognose"
    prognose_to_folder(diagnosis, prognosis, FAST)
    pdf = root / "report.pdf"
    summary = build_report([fleet, diagnosis, prognosis], pdf)
    mp.undo()
    pages = _pages(pdf)
    return {"root": root, "fleet": fleet, "diagnosis": diagnosis, "prognosis": prognosis, "pdf": pdf,
            "summary": summary, "pages": pages, "text": "\n".join(pages)}


def _pages(pdf: Path) -> list[str]:
    """The text of each page; the zero-width spaces the template puts after '_' in monospace cells removed."""
    return [p.extract_text().replace("\u200b", "") for p in pypdf.PdfReader(pdf).pages]


def _section(pages: list[str], title: str, following: str) -> str:
    """The text of a section: from the page whose top holds its numbered heading to the next section's."""
    text = "\n".join(pages)
    start = re.search(rf"\n\d+ {title}\n", text)
    end = re.search(rf"\n\d+ {following}\n", text)
    assert start and end, (title, following)
    return text[start.end():end.start()]


def _numbers(line: str) -> list[str]:
    return re.findall(r"−?\d+(?:\.\d+)?", line)


def test_the_report_holds_a_section_for_each_phm_folder_and_the_phm_verdicts(chain):
    s = chain["summary"]
    fleet_sections = tuple(t for t in s.sections if t.startswith("Fleet "))
    assert fleet_sections == ("Fleet database", "Fleet diagnosis", "Fleet prognosis")
    assert "Other results" not in s.sections
    # the figures the folders wrote: the diagnosis's feature trends and the prognosis's three (the synthetic fleet
    # has none)
    assert s.figures == 1 + 3
    # the eight bench, calibration and linear-analysis requirements are open (no such folder), the PHM ones
    # evaluated
    assert s.passed + s.failed == 8 and s.open == 8


def test_the_fleet_section_tabulates_every_actuator_from_the_truth_table(chain):
    fleet = _section(chain["pages"], "Fleet database", "Fleet diagnosis")
    truth = pd.read_parquet(chain["fleet"] / "truth.parquet")
    first = truth[truth["campaign"] == "wear"].sort_values(["actuator", "flight"]).groupby("actuator").first()
    summary = load_folder(chain["fleet"]).summary
    for a, row in first.iterrows():
        line = next(x for x in fleet.splitlines() if re.match(rf"{a} —", x))  # no Archard coefficient: "—"
        gap, leak, flights, *_ = _numbers(line[2:])
        assert float(gap) == pytest.approx(row["gap_um"], rel=5e-3)
        assert float(leak) == pytest.approx(row["leak_lpm_270bar"], rel=5e-3)
        assert int(flights) == SMALL["wear_flights"]
        assert f"{summary['t_eol_fh'][a]:.1f}" in line
    # the tolerance scatter: f_SVfb's spread across the actuators' first flights, recomputed here
    features = pd.read_parquet(chain["fleet"] / "features.parquet")
    levels = features[(features["campaign"] == "wear") & (features["flight"] == 0)].groupby("actuator")["f_SVfb"]
    cv = 100 * levels.mean().std(ddof=1) / levels.mean().mean()
    line = next(x for x in fleet.splitlines() if x.startswith("f_SVfb "))
    assert float(_numbers(line)[-1]) == pytest.approx(cv, abs=0.051)


def test_the_diagnosis_section_shows_the_folder_figures_beside_the_seed(chain):
    diag = _section(chain["pages"], "Fleet diagnosis", "Fleet prognosis")
    s = load_folder(chain["diagnosis"]).summary
    assert re.search(rf"False alarms \(alarmed healthy flights\) {s['false_alarms']} of {s['healthy_flights']} 0",
                     diag)
    leak = s["mean_leakage_at_detection_lpm_270bar"]
    assert re.search(rf"Mean leakage at detection \(L/min at 270 bar\) {leak:.3g} 3\.03", diag)
    onset = f"{100 * s['classification_rate_onset']:.1f}".rstrip("0").rstrip(".")
    assert re.search(rf"Classification rate at onset severity {onset} % 88 %", diag)
    for d in s["detections"]:
        assert f"\n{d['actuator']} {fmt(d['t_detect_fh'])} {fmt(d['leak_lpm_270bar_at_detection'], 3)} " in diag, d
    # the confusion matrix at mild severity as the folder's table holds it, row by row
    cm = pd.read_parquet(chain["diagnosis"] / "confusion_mild.parquet")
    for _, row in cm.iterrows():
        counts = " ".join(str(int(row[c])) for c in cm.columns if c != "true_mode")
        assert f"{row['true_mode']} {counts}" in diag.replace("\n", " ").replace("_ ", "_"), row["true_mode"]


def test_thresholds_and_the_tolerance_scatter_are_in_the_features_display_units(chain):
    """f_HALeak is m/Pa in the folders (phm/features.py) and µm/bar in the document: x 1e6 um/m x 1e5 Pa/bar;
    f_SVfb m/A -> mm/A: x 1e3; a dimensionless feature (f_LVDT) unchanged."""
    from reports.sections.diagnosis import thresholds_table
    from reports.sections.fleet import scatter_table

    table = thresholds_table(load_folder(chain["diagnosis"]))
    th = pd.read_parquet(chain["diagnosis"] / "thresholds.parquet")
    pooled = th[th["actuator"] == (-1 if (th["actuator"] == -1).any() else th["actuator"].min())]
    rows = {r[0]: r[1:] for r in table.rows}
    assert {"f_HALeak (µm/bar)", "f_SVfb (mm/A)", "f_LVDT"} <= set(rows)
    for feature, label, factor in (("f_HALeak", "f_HALeak (µm/bar)", 1e11), ("f_SVfb", "f_SVfb (mm/A)", 1e3),
                                   ("f_LVDT", "f_LVDT", 1.0)):
        first = pooled[pooled["feature"] == feature].iloc[0]
        column = list(table.columns).index(str(first["phase"])) - 1 if "phase" in pooled else 0
        expected = f"{fmt(first['lower'] * factor, 3)} .. {fmt(first['upper'] * factor, 3)}"
        assert rows[label][column] == expected, feature
    scatter = {r[0]: r for r in scatter_table(load_folder(chain["fleet"])).rows}
    features = pd.read_parquet(chain["fleet"] / "features.parquet")
    means = features[(features["campaign"] == "wear") & (features["flight"] == 0)].groupby("actuator")["f_SVfb"]
    assert scatter["f_SVfb (mm/A)"][2] == fmt(means.mean().mean() * 1e3)


def test_the_prognosis_section_gives_the_metrics_per_actuator_and_the_fleet_means(chain):
    prog = _section(chain["pages"], "Fleet prognosis", "Deviations and anomalies")
    s = load_folder(chain["prognosis"]).summary
    ra = f"{100 * s['mean_RA']:.1f}".rstrip("0").rstrip(".").replace("-", "−")
    assert re.search(rf"Relative accuracy RA at λ {ra} % 88\.2 %", prog)
    assert re.search(rf"Prognostic horizon PH \(FH\) {s['mean_PH_FH']:.3g} 44\.6", prog)
    assert "Cumulative relative accuracy CRA" in prog and "86.1 %" in prog
    for a in s["actuators"]:
        row = f"\n{a['actuator']} {fmt(a['t_detect_fh'])} {fmt(a['t_eol_fh'])} {a['predictions']} "
        assert row in prog, a
    # the three figures the prognosis wrote are in the document
    flat = re.sub(r"\s+", " ", prog)
    for caption in ("Predicted RUL", "Alpha-lambda: the RUL predictions", "Risk of failure"):
        assert caption in flat
    # the RUL-vs-time caption states the cone and the folder's α and λ
    assert re.search(r"Predicted RUL \(median and 5-95 % interval\) against the true RUL, per actuator, inside "
                     rf"the α-λ cone.*; α = {fmt(s['alpha'])}, λ = {fmt(s['lam'])} \(prognose\)", flat)


def test_every_phm_requirement_passes_or_fails_as_its_value_says(chain):
    folders = [load_folder(chain[k]) for k in ("fleet", "diagnosis", "prognosis")]
    results = {r.id: r for r in evaluate_requirements(load_requirements(), folders)}
    d, p = folders[1].summary, folders[2].summary
    leaks = [x["leak_lpm_270bar_at_detection"] for x in d["detections"]]
    expected = {
        "PHM-001": d["false_alarms"] <= 0, "PHM-002": d["missed_detections"] <= 0,
        "PHM-003": max(leaks) <= 3.03, "PHM-004": d["classification_rate_onset"] >= 0.85,
        "PHM-005": d["classification_rate_mild"] >= 0.95, "PHM-006": p["mean_RA"] >= 0.8,
        "PHM-007": p["mean_CRA"] >= 0.8, "PHM-008": p["mean_PH_FH"] >= 40.0,
    }
    assert {k: results[k].verdict for k in PHM_IDS} == {k: "PASS" if v else "FAIL" for k, v in expected.items()}


@pytest.mark.parametrize(("ident", "kind", "key", "passing", "failing"), [
    ("PHM-001", "diagnosis", "false_alarms", 0, 1),
    ("PHM-002", "diagnosis", "missed_detections", 0, 2),
    ("PHM-004", "diagnosis", "classification_rate_onset", 0.85, 0.8499),
    ("PHM-005", "diagnosis", "classification_rate_mild", 0.998, 0.9),
    ("PHM-006", "prognosis", "mean_RA", 0.882, 0.79),
    ("PHM-007", "prognosis", "mean_CRA", 0.861, 0.5),
    ("PHM-008", "prognosis", "mean_PH_FH", 44.6, 39.9),
])
def test_each_phm_requirement_can_fail(chain, ident, kind, key, passing, failing):
    folder = load_folder(chain[kind])
    verdicts = []
    for value in (passing, failing):
        edited = dataclasses.replace(folder, summary={**folder.summary, key: value})
        result = {r.id: r for r in evaluate_requirements(load_requirements(), [edited])}[ident]
        verdicts.append(result.verdict)
    assert verdicts == ["PASS", "FAIL"]


def test_the_detection_leakage_requirement_fails_on_the_worst_actuator_and_is_open_on_a_missed_one(chain):
    folder = load_folder(chain["diagnosis"])
    detections = [dict(d, leak_lpm_270bar_at_detection=1.0) for d in folder.summary["detections"]]

    def verdict(dets):
        edited = dataclasses.replace(folder, summary={**folder.summary, "detections": dets})
        return {r.id: r for r in evaluate_requirements(load_requirements(), [edited])}["PHM-003"]

    assert verdict(detections).verdict == "PASS"
    late = [*detections[:-1], dict(detections[-1], leak_lpm_270bar_at_detection=3.5)]
    assert (verdict(late).verdict, verdict(late).value) == ("FAIL", "3.500 L/min (detections point 4)")
    missed = [*detections[:-1], dict(detections[-1], leak_lpm_270bar_at_detection=None)]
    assert verdict(missed).verdict == "OPEN"  # PHM-002 fails it: a missed detection is not a pass


def test_phm_requirements_do_not_apply_to_a_report_without_phm_folders(chain, tmp_path):
    from report_examples import make_linearize

    lin = load_folder(make_linearize(tmp_path / "lin"))
    ids = [r.id for r in evaluate_requirements(load_requirements(), [lin])]
    assert not any(i.startswith("PHM-") for i in ids) and "LIN-001" in ids
    with_diag = [r.id for r in evaluate_requirements(load_requirements(), [lin, load_folder(chain["diagnosis"])])]
    assert [i for i in with_diag if i.startswith("PHM-")] == PHM_IDS[:5]  # the prognosis ones need its folder


def test_a_fleet_without_wear_is_not_detected_and_fails_its_requirements(tmp_path):
    from phm.diagnosis import diagnose_to_folder

    still = fleet_folder(tmp_path / "still", np.random.default_rng(18), wear=False, wear_flights=15)
    diagnose_to_folder(still, tmp_path / "diag")
    results = {r.id: r for r in evaluate_requirements(load_requirements(), [load_folder(tmp_path / "diag")])}
    assert results["PHM-002"].verdict == "FAIL"  # every wear actuator missed
    assert results["PHM-003"].verdict == "OPEN"  # no leakage at detection to judge


@pytest.fixture(scope="module")
def doe(tmp_path_factory):
    """A 2^2 factorial of the real model: the seal gap and the spool underlap against the leakage at 270 bar."""
    from workbench.doe import make_factor
    from workbench.doe.designs import full_factorial
    from workbench.doe.run import run_doe_to_folder
    from workbench.doe.sweepfile import make_sweep

    root = tmp_path_factory.mktemp("doe-report")
    factors = [make_factor("h_leak", unit="um", levels=[6.2, 8.2]),
               make_factor("spool_underlap", unit="um", levels=[-1.5, 2.5])]
    mp = pytest.MonkeyPatch()
    mp.setenv("SOURCE_DATE_EPOCH", CREATED)
    run_doe_to_folder(make_sweep(full_factorial(factors), ["leak_270bar"], name="seal corners"), root / "doe",
                      scheduler="inline", progress=False)
    summary = build_report([root / "doe"], root / "report.pdf")
    mp.undo()
    pages = _pages(root / "report.pdf")
    return {"folder": root / "doe", "summary": summary, "pages": pages}


def test_an_analysed_doe_folder_reports_and_a_tampered_analysis_is_refused(doe, tmp_path, monkeypatch):
    """`doe analyze` amends the folder's manifest (analysis/ listed, the step recorded, re-signed): the report
    takes the folder and shows the analysis figures; an analysis file changed afterwards is refused, and so is
    an analysis of a folder whose summary was changed."""
    import json
    import shutil

    from bench_data.errors import BadInputError
    from workbench.doe.analysis import analyze_folder

    monkeypatch.setenv("SOURCE_DATE_EPOCH", CREATED)
    folder = tmp_path / "doe"
    shutil.copytree(doe["folder"], folder)
    analyze_folder(folder)
    analyze_folder(folder)  # again: analysis/ replaced, one more amendment
    manifest = json.loads((folder / "manifest.json").read_text())
    assert {"analysis/analysis.json", "analysis/main_effects_leak_270bar.svg",
            "analysis/interactions_leak_270bar.svg"} <= set(manifest["files"])
    assert [a["command"] for a in manifest["amendments"]] == ["doe analyze", "doe analyze"]
    assert manifest["amendments"][-1]["config"] == {"responses": ["leak_270bar"]}
    summary = build_report([folder], tmp_path / "r.pdf")
    text = " ".join(_pages(tmp_path / "r.pdf"))
    assert "Design of experiments" in summary.sections
    assert "Main effects on leak_270bar: mean response at each factor level (doe, workbench doe analyze)" in text
    assert "Two-factor interactions of leak_270bar (doe, workbench doe analyze)" in text
    assert summary.figures == doe["summary"].figures + 2

    result = folder / "analysis" / "analysis.json"
    result.write_text(result.read_text().replace('"design"', '"Design"'))
    with pytest.raises(BadInputError, match=r"analysis/analysis\.json: file does not match its SHA-256 in the "
                                            r"manifest \(modified after the folder was written\); result folder "
                                            r"'doe' refused \(not verified\)$"):
        build_report([folder], tmp_path / "r2.pdf")

    shutil.rmtree(folder)
    shutil.copytree(doe["folder"], folder)
    recorded = folder / "summary.json"
    recorded.write_text(recorded.read_text().replace('"done": 4', '"done": 5'))
    with pytest.raises(BadInputError, match=r"summary\.json: does not match its SHA-256 in the manifest "
                                            r"\(modified after the folder was written\); the folder is not "
                                            r"amended$"):
        analyze_folder(folder)
    assert not (folder / "analysis").exists()


def test_the_doe_section_gives_the_design_table_main_effects_and_interactions(doe):
    assert "Design of experiments" in doe["summary"].sections and "Other results" not in doe["summary"].sections
    text = _section(doe["pages"], "Design of experiments", "Deviations and anomalies")
    points = pd.read_parquet(doe["folder"] / "points.parquet")
    lpm = points["leak_270bar"].to_numpy() * 6e4  # m^3/s -> L/min
    assert "Factors of doe" in text and "full-factorial of 4 points over 2 factors" in text
    for row, q in zip(points.itertuples(), lpm, strict=True):  # the design table, one line per point
        assert f"\n{row.point} {fmt(row.h_leak)} {fmt(row.spool_underlap)} {fmt(q)} done" in text, row
    # main effects and the 2^2 effects, by hand: high minus low averaged over the other factor, and the interaction
    hi, lo = points["h_leak"] == 8.2, points["h_leak"] == 6.2
    up = points["spool_underlap"] == 2.5
    y = pd.Series(lpm)
    for level, mask in ((6.2, lo), (8.2, hi)):
        assert f"h_leak {fmt(level)} {fmt(y[mask].mean())} 2" in text
    effect_h = y[hi].mean() - y[lo].mean()
    interaction = (y[hi & up].mean() - y[lo & up].mean() - y[hi & ~up].mean() + y[lo & ~up].mean()) / 2
    effects = dict(re.findall(r"\n(h_leak|spool_underlap|h_leak:spool_underlap) (−?[\d.e−]+)", text))
    assert float(effects["h_leak"]) == pytest.approx(effect_h, rel=1e-3)
    assert effect_h > 0  # a wider seal gap leaks more
    # the underlap does not reach the piston seal: no main effect, no interaction (to the solver's tolerance)
    assert abs(float(effects["spool_underlap"].replace("−", "-"))) < 1e-6 * effect_h + 1e-9
    assert abs(interaction) < 1e-6 * effect_h + 1e-9


def test_the_rul_plot_draws_the_alpha_lambda_cone_where_it_must_be():
    """A hand-made actuator: first prediction at 100 FH, end of life at 200 FH, α = 0.2, λ = 0.5. The cone runs
    from (100, 0.8 x 100 .. 1.2 x 100 FH) to (200, 0); t_λ = 100 + 0.5 x 100 = 150 FH; the median of the samples
    is drawn at every prediction time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phm.prognose import plot_rul_vs_time

    t = np.array([100.0, 120.0, 140.0, 160.0])
    samples = np.array([[90.0, 100.0, 130.0], [70.0, 80.0, 85.0], [50.0, 60.0, 61.0], [30.0, 45.0, 48.0]])
    fig = plot_rul_vs_time({3: {"t": t, "samples": samples, "t_eol": 200.0}}, alpha=0.2, lam=0.5)
    ax = fig.axes[0]
    lines = {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid()}
    assert set(lines) == {"true_rul", "cone_upper", "cone_lower", "t_lambda", "rul_median"}
    np.testing.assert_allclose(lines["true_rul"].get_xydata(), [[100, 100], [200, 0]])
    np.testing.assert_allclose(lines["cone_upper"].get_xydata(), [[100, 120], [200, 0]])
    np.testing.assert_allclose(lines["cone_lower"].get_xydata(), [[100, 80], [200, 0]])
    assert list(lines["t_lambda"].get_xdata()) == [150.0, 150.0]
    np.testing.assert_allclose(lines["rul_median"].get_xydata(), np.c_[t, [100, 80, 60, 45]])
    assert ax.get_ylim() == (0.0, 240.0)  # the cone in view: twice its top, 2 x 1.2 x 100 FH
    legend = [x.get_text() for x in ax.get_legend().get_texts()]
    assert "±α cone (α = 0.2)" in legend and "t_λ (λ = 0.5)" in legend
    plt.close(fig)
    # without α and λ: the truth and the predictions only
    fig = plot_rul_vs_time({3: {"t": t, "samples": samples, "t_eol": 200.0}})
    assert {ln.get_gid() for ln in fig.axes[0].get_lines()} == {"true_rul", "rul_median"}
    plt.close(fig)
