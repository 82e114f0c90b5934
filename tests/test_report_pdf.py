"""`workbench report` end to end: real result folders in, a PDF/A-3b document out, read back with pypdf.

The bench-inspect folder holds the real inspection of the shipped sample runs (plus one unreadable file), the
simulate folder is written by the real `workbench simulate`; fit and linearize folders follow reports/SCHEMAS.md
(`tests/report_examples.py`). The fit carries one parameter on its optimiser bound on purpose (CAL-003 FAIL).
The text is read back exactly as the PDF holds it: no zero-width or soft characters are stripped.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pypdf
import pytest
from report_examples import (
    CREATED,
    HOLDOUT,
    RUNS,
    make_bench_inspect,
    make_fit,
    make_linearize,
    make_other,
    sample_files,
)

from reports import ReportMeta, Signatory, build_report
from reports.sections import section_kinds
from reports.units import fmt

SECTION_TITLES = [
    "Document control", "Contents", "List of figures", "List of tables", "Abbreviations", "1 Summary sheet",
    "2 Scope and documents", "3 Configuration and traceability", "4 Method and test matrix",
    "5 Results versus requirements", "6 Bench data", "7 Simulation", "8 Calibration", "9 Linear analysis",
    "10 Deviations and anomalies", "11 Conclusions", "A Data index", "B Bench-run metadata",
    "C Configuration listing",
]
META = ReportMeta(doc_number="EHSA-TR-0042", revision="B", prepared=Signatory("A. Tester", "Test engineer"),
                  checked=Signatory("C. Checker", "Independent checker"), programme="Wide-body PFC retrofit")


def flat(pages: list[str]) -> str:
    """The text of the pages with every run of white space as one space (cells wrap anywhere)."""
    text = re.sub(r"(?<=\w[-_])\s+(?=\w)", "", " ".join(pages))  # a word broken after its hyphen or "_"
    return re.sub(r"\s+", " ", text)


def run_cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "SOURCE_DATE_EPOCH": CREATED, "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "workbench", *args], capture_output=True, text=True, env=env)


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("results")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", CREATED)
        broken = root / "broken.csv"
        broken.write_text("time,rod_position\n")
        out = {
            "inspect": make_bench_inspect(root / "inspect", sample_files() + [broken]),
            "fit": make_fit(root / "fit", fail=("bound",)),
            "lin": make_linearize(root / "lin"),
        }
    sim = run_cli("-q", "simulate", "--scenario", "step", "--duration", "0.1s", "--method", "idas",
                  "--out", str(root / "sim"))
    assert sim.returncode == 0, sim.stderr
    out["sim"] = root / "sim"
    return out


@pytest.fixture(scope="module")
def report(folders, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "report.pdf"
    order = [folders[k] for k in ("inspect", "sim", "fit", "lin")]
    summary = build_report(order, out, meta=META)
    reader = pypdf.PdfReader(out)
    pages = [p.extract_text().replace("\xa0", " ") for p in reader.pages]
    return summary, reader, pages, out


def test_every_section_is_there_in_order(report):
    summary, _, pages, _ = report
    text = "\n".join(pages)
    positions = [text.find(f"\n{title}\n") for title in SECTION_TITLES]
    assert -1 not in positions, [t for t, p in zip(SECTION_TITLES, positions, strict=True) if p < 0]
    assert positions == sorted(positions)
    assert summary.sections == (
        "Cover", "Document control", "Contents", "Abbreviations", "Summary sheet", "Scope and documents",
        "Configuration and traceability", "Method and test matrix", "Results versus requirements", "Bench data",
        "Simulation", "Calibration", "Linear analysis", "Deviations and anomalies", "Conclusions", "Data index",
        "Bench-run metadata", "Configuration listing",
    )


def test_the_cover_and_document_control_name_the_document_and_the_unit(report):
    _, _, pages, _ = report
    cover = pages[0]
    for expected in ("Document number EHSA-TR-0042", "Revision B", "Date 2026-01-01",
                     "Programme Wide-body PFC retrofit", "Item part number EHSA-A350-P",
                     "Item serial number SN-0042", "Data source synthetic sample (7 runs): simulated data"):
        assert expected in cover
    assert "DRAFT" not in "".join(pages)  # a document number was given
    control = pages[1]
    assert "Prepared A. Tester Test engineer 2026-01-01" in control
    assert "Checked C. Checker Independent checker —" in control
    assert "B 2026-01-01 First issue A. Tester" in control


def _requirement_rows(pages: list[str], next_section: str = "6 Bench data") -> dict[str, str]:
    """Requirement id -> its verdict, read from the results table (row text runs from one id to the next)."""
    text = "\n".join(pages)
    start = text.rindex("\n5 Results versus requirements\n")
    table = text[start:text.rindex(f"\n{next_section}\n")]
    ids = re.findall(r"^([A-Z]{3}-\d{3})$", table, flags=re.M)
    verdicts = {}
    for here, nxt in zip(ids, [*ids[1:], None], strict=True):
        row = table[table.index(f"\n{here}\n"): table.index(f"\n{nxt}\n") if nxt else None]
        verdicts[here] = re.findall(r"\b(PASS|FAIL|OPEN|FLAGGED)\b", row)[-1]
    return verdicts


def test_the_requirement_table_gives_each_verdict_and_the_summary_counts_them(report):
    summary, _, pages, _ = report
    verdicts = _requirement_rows(pages)
    # One bench file is unreadable (BEN-001) and viscous friction was put on its upper bound (CAL-003).
    assert verdicts == {"BEN-001": "FAIL", "CAL-001": "PASS", "CAL-002": "PASS", "CAL-003": "FAIL",
                        "CAL-004": "PASS", "CAL-005": "PASS", "LIN-001": "PASS", "LIN-002": "PASS"}
    assert (summary.verdict, summary.passed, summary.failed, summary.open, summary.flagged) == ("FAIL", 6, 2, 0, 0)
    sheet = next(p for p in pages if "\n1 Summary sheet\n" in p)
    assert "Overall verdict\nFAIL\n6 passed · 2 failed · 0 open · 0 flagged" in sheet
    text = flat(pages)
    assert "30000 N*s/m (viscous_friction)" in text and "+0 % of half band" in text
    assert "96.60 % (T04-load60)" in text  # the worst held-out rod-position fit
    assert "55.30 deg (sweep point 4)" in text and "± 2.10 deg (95 %)" in text  # LIN-001 with its U95
    # no summary paths or internal names in the document
    for internal in ("fit:validation", "[*]", "sweep[", "Seed Table", "identifiable=true"):
        assert internal not in text, internal


def test_a_deliberately_failing_and_an_open_requirement_from_an_engineers_file(folders, tmp_path):
    req = tmp_path / "req.toml"
    req.write_text("""
[document]
id = "RQ-77"
title = "Customer acceptance"
revision = "C"

[[requirement]]
id = "CUS-001"
text = "Held-out rod-position fit of at least 98 %"
source = "fit:validation[*].fit.rod_position"
aggregate = "min"
compare = ">="
limit = 98.0
unit = "%"

[[requirement]]
id = "CUS-002"
text = "Prognostic horizon of at least 40 flight hours"
source = "fleet:prognostic_horizon_h"
compare = ">="
limit = 40.0
unit = "h"
""")
    summary = build_report([folders["fit"]], tmp_path / "r.pdf", requirements=req, meta=META)
    pages = [p.extract_text() for p in pypdf.PdfReader(tmp_path / "r.pdf").pages]
    text = flat(pages)
    assert (summary.passed, summary.failed, summary.open, summary.verdict) == (0, 1, 1, "FAIL")
    assert "96.60 % (T04-load60)" in text and "−1.40 %" in text
    assert "no 'fleet' result folder given" in text
    assert "RQ-77" in text and "Customer acceptance" in text
    # Only what a fit folder supports: no bench, simulation or linear-analysis section.
    assert "Calibration" in summary.sections and "Bench data" not in summary.sections
    assert "Linear analysis" not in summary.sections and "Simulation" not in summary.sections


def test_figure_and_table_counts_match_the_lists_and_the_captions(report, folders):
    summary, _, pages, _ = report
    text = "\n".join(pages)
    captions_t = re.findall(r"^Table (\d+): ", text, flags=re.M)
    captions_f = re.findall(r"^Figure (\d+): ", text, flags=re.M)
    assert [int(n) for n in captions_t] == list(range(1, summary.tables + 1))
    assert [int(n) for n in captions_f] == list(range(1, summary.figures + 1))
    listed_t = re.findall(r"^Table (\d+) \S.*\.\s\.", text, flags=re.M)
    listed_f = re.findall(r"^Figure (\d+) \S.*\.\s\.", text, flags=re.M)
    assert len(listed_t) == summary.tables and len(listed_f) == summary.figures
    # Figures: the simulation response, one overlay per held-out run, the Bode diagram.
    assert summary.figures == 1 + len(HOLDOUT) + 1
    # One compact table of all runs in the bench section; one metadata table per file in the appendix.
    files = len(sample_files()) + 1
    overview = r"^Table \d+: Bench runs: conditions, acquisition and validation"
    assert len(re.findall(overview, text, flags=re.M)) == 1
    assert len(re.findall(r"^Table \d+: Metadata of run ", text, flags=re.M)) == files
    for ident, *_ in RUNS:
        assert f"Metadata of run {ident}" in text
    bench = text[text.index("\n6 Bench data\n"):text.index("\n7 Simulation\n")]
    assert "2026-12-01" in bench  # the run dates


def test_every_page_says_page_x_of_y_with_the_document_number(report):
    summary, reader, pages, _ = report
    assert summary.pages == len(reader.pages) > 20
    for i, page in enumerate(pages, 1):
        assert "EHSA-TR-0042 Rev. B" in page
        assert f"Page {i} of {summary.pages}" in page


def test_the_manifests_and_the_requirements_are_attached(report, folders):
    summary, reader, _, _ = report
    attached = reader.attachments
    expected = {f"manifest-0{i}-{name}.json": folders[name] / "manifest.json"
                for i, name in enumerate(("inspect", "sim", "fit", "lin"), 1)}
    assert set(attached) == {*expected, "requirements.toml"} == set(summary.attachments)
    for name, path in expected.items():
        assert attached[name] == [path.read_bytes()]
        assert json.loads(attached[name][0])["kind"] == json.loads(path.read_text())["kind"]
    assert b"[[requirement]]" in attached["requirements.toml"][0]


def test_the_pdf_identifies_itself_as_pdf_a_3b_with_only_embedded_fonts(report):
    _, reader, _, _ = report
    xmp = reader.xmp_metadata
    ns = "http://www.aiim.org/pdfa/ns/id/"
    part = [n.firstChild.data for n in xmp.get_element("", ns, "part")]
    conformance = [n.firstChild.data for n in xmp.get_element("", ns, "conformance")]
    assert (part, conformance) == (["3"], ["B"])
    assert reader.metadata.title == META.title
    fonts = set()
    for page in reader.pages:
        for font in (page["/Resources"].get("/Font") or {}).values():
            font = font.get_object()
            descendant = font["/DescendantFonts"][0].get_object() if "/DescendantFonts" in font else font
            descriptor = descendant["/FontDescriptor"].get_object()
            assert any(k in descriptor for k in ("/FontFile", "/FontFile2", "/FontFile3"))
            fonts.add(str(font["/BaseFont"]).split("+")[-1].removesuffix("-Identity-H"))
    assert fonts <= {"LibertinusSerif-Regular", "LibertinusSerif-Bold", "DejaVuSansMono", "LibertinusSerif-Italic",
                     "NewCM10-Regular", "NewCMMath-Regular", "DejaVuSansMono-Bold"}, fonts


def test_traceability_lists_software_and_every_input_digest(report, folders):
    _, _, pages, _ = report
    text = flat(pages)
    manifest = json.loads((folders["fit"] / "manifest.json").read_text())
    assert manifest["software"]["git_commit"] in text
    for path, digest in manifest["inputs"].items():
        assert digest in text and Path(path).name in text
    for name, version in manifest["software"]["dependencies"].items():
        assert f" {name} {version} " in text
    assert "Test matrix" in text and "3 run(s): leak 0 L/min, 3.03 L/min" in text


def test_deviations_name_the_anomalies(report):
    _, _, pages, _ = report
    text = flat(pages)
    section = text[text.rindex(" 10 Deviations and anomalies "):text.rindex(" 11 Conclusions ")]
    assert "air_fraction" in section and "Parameter not determined" in section
    assert "coloured residuals on T03-load30" in section  # solver warning
    assert "broken.csv" in section  # unreadable bench file
    assert "CAL-003" in section and "BEN-001" in section
    # once each: the same finding from several folders is one row; every row has a disposition ("open" here)
    assert section.count("Modified software") <= 1 and section.count("CAL-003") == 1
    rows = re.findall(r" (\d+) (?:Requirement|Parameter|Warning|Invalid|Modified|Unidentified|Excluded)", section)
    assert rows and section.count(" open") >= len(rows)
    conclusions = text[text.rindex(" 11 Conclusions "):]
    assert "have no disposition yet" in conclusions and "Every requirement is met" not in conclusions


def test_the_same_inputs_give_the_same_bytes(report, folders, tmp_path):
    summary, _, _, out = report
    again = build_report([folders[k] for k in ("inspect", "sim", "fit", "lin")], tmp_path / "again.pdf", meta=META)
    assert (tmp_path / "again.pdf").read_bytes() == out.read_bytes()
    assert again.sha256 == summary.sha256


def test_the_cli_writes_the_report_and_prints_its_summary(folders, tmp_path):
    out = tmp_path / "sub" / "cli.pdf"
    done = run_cli("report", str(folders["fit"]), str(folders["lin"]), "--out", str(out), "--doc-number",
                   "EHSA-TR-9", "--revision", "C", "--prepared", "P. Rep", "--json")
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout)
    assert printed["out"] == str(out) and printed["verdict"] == "FAIL" and printed["doc_number"] == "EHSA-TR-9"
    assert out.is_file() and printed["pages"] == len(pypdf.PdfReader(out).pages)


def _damage_manifest(folder: Path) -> None:
    (folder / "manifest.json").write_text("{not json")


@pytest.mark.parametrize("case", ["missing folder", "malformed manifest", "bad requirements", "no requirements",
                                  "bad date"])
def test_bad_input_is_one_line_exit_2_and_no_pdf(folders, tmp_path, case):
    import shutil

    fit = tmp_path / "fit"
    shutil.copytree(folders["fit"], fit)
    out = tmp_path / "r.pdf"
    args = [str(fit), "--out", str(out)]
    if case == "missing folder":
        args[0] = str(tmp_path / "nothing")
        expected = f"error: {tmp_path / 'nothing'}: no such result folder"
    elif case == "malformed manifest":
        _damage_manifest(fit)
        expected = f"error: {fit / 'manifest.json'}: malformed JSON at line 1 column 2: Expecting property name " \
                   "enclosed in double quotes"
    elif case == "bad requirements":
        req = tmp_path / "req.toml"
        req.write_text('[[requirement]]\nid = "X"\ntext = "t"\nsource = "fit:a"\ncompare = ">="\n')
        args += ["--requirements", str(req)]
        expected = f"error: {req}: requirement 'X': '>=' needs a numeric limit"
    elif case == "no requirements":
        args += ["--requirements", str(tmp_path / "absent.toml")]
        expected = f"error: {tmp_path / 'absent.toml'}: no such requirements file"
    else:
        args += ["--date", "01/02/2026"]
        expected = "error: --date: not an ISO date (YYYY-MM-DD): '01/02/2026'"
    done = run_cli("report", *args)
    assert (done.returncode, done.stderr.strip(), done.stdout) == (2, expected, "")
    assert not out.exists() and list(tmp_path.glob(".r.pdf*")) == []


def test_a_new_section_kind_is_one_module_and_one_template_part():
    templates = Path(__file__).resolve().parents[1] / "reports" / "templates" / "parts"
    kinds = [k.kind for k in section_kinds()]
    assert sorted(kinds) == sorted(p.stem for p in templates.glob("*.typ"))
    assert len(kinds) == len(set(kinds))


def test_reports_reads_folders_without_importing_any_solver(folders, tmp_path):
    code = (
        "import sys\n"
        "from reports import build_report\n"
        f"build_report([{str(folders['fit'])!r}, {str(folders['lin'])!r}], {str(tmp_path / 'r.pdf')!r})\n"
        "heavy = ('casadi', 'cvxpy', 'osqp', 'identification', 'workbench.model', 'workbench.simulation', 'phm')\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in heavy or m.startswith(heavy)))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_a_folder_of_a_kind_without_a_section_goes_to_other_results(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", CREATED)
    doe = make_other(tmp_path / "doe")
    summary = build_report([doe], tmp_path / "r.pdf")
    text = flat([p.extract_text() for p in pypdf.PdfReader(tmp_path / "r.pdf").pages])
    assert "Other results" in summary.sections and "Calibration" not in summary.sections
    assert "max_pressure_gain_sensitivity 0.4200" in text and "design latin hypercube" in text
    # Nothing the default requirements need is in a DOE folder: every one is open, and so is the verdict.
    assert (summary.passed, summary.failed, summary.open, summary.verdict) == (0, 0, 8, "OPEN")


def test_a_real_linearize_folder_gives_the_linear_section_and_its_margin_verdicts(tmp_path):
    """The folder `workbench linearize` writes; the expected verdicts come straight from its summary.json."""
    lin = tmp_path / "lin"
    done = run_cli("-q", "linearize", "--at", "ps=345 bar, load=30 %, x=0 mm, leak=0 L/min", "--sweep",
                   "leak=0:3 L/min:2", "--out", str(lin))
    assert done.returncode == 0, done.stderr
    s = json.loads((lin / "summary.json").read_text())
    summary = build_report([lin], tmp_path / "r.pdf", meta=META)
    pages = [p.extract_text() for p in pypdf.PdfReader(tmp_path / "r.pdf").pages]
    verdicts = _requirement_rows(pages, next_section="6 Linear analysis")

    def worst(key: str) -> float:
        values = [s["margins"][key], *(p["margins"][key] for p in s["sweep"])]
        return min(float(v) for v in values)  # "inf" parses as infinity

    assert verdicts["LIN-001"] == ("PASS" if worst("phase_deg") >= 45 else "FAIL")
    assert verdicts["LIN-002"] == ("PASS" if worst("gain_db") >= 6 else "FAIL")
    assert {verdicts[k] for k in ("BEN-001", "CAL-001", "CAL-002", "CAL-003", "CAL-004", "CAL-005")} == {"OPEN"}
    assert "Linear analysis" in summary.sections and summary.figures == len(
        {p.stem for p in lin.iterdir() if p.suffix in (".svg", ".png")})
    text = flat(pages)
    assert f"Valve flow gain Kq {fmt(s['Kq'] * 60)} — (L/min)/mm" in text  # m^2/s -> (L/min)/mm; no U given
    assert f"Phase margin {fmt(s['margins']['phase_deg'])} — deg" in text
    # omega_h and zeta_h of one pole pair (Hz), the rigid-link formula apart and labelled
    assert f"fh {fmt(s['omega_h'] / (2 * math.pi))} — Hz" in text
    assert f"sqrt(Kh/m), for comparison only fh,rigid {fmt(s['omega_h_rigid'] / (2 * math.pi))}" in text
    assert "rad/s" not in text  # one frequency unit


DOCUMENT = """
title = "Calibration report, unit SN-0042"
doc_number = "EHSA-TR-0077"
revision = "B"
date = 2026-02-03
prepared = { name = "A. Tester", date = 2026-02-02 }
approved = { name = "D. Authority", role = "Chief engineer", date = 2026-02-05 }

[[revision_history]]
revision = "A"
date = 2026-01-10
description = "First issue"
author = "A. Tester"

[[revision_history]]
revision = "B"
date = 2026-02-03
description = "Held-out runs extended to 60 % load"
author = "A. Tester"

[[applicable]]
ident = "EHSA-SPEC-100"
title = "Primary flight-control EHSA specification"
revision = "D"
"""


def test_the_document_file_sets_control_data_and_options_override_it(folders, tmp_path):
    doc = tmp_path / "doc.toml"
    doc.write_text(DOCUMENT)
    out = tmp_path / "r.pdf"
    done = run_cli("report", str(folders["fit"]), "--out", str(out), "--document", str(doc), "--checked",
                   "C. Checker", "--revision", "C", "--json")
    assert done.returncode == 0, done.stderr
    pages = [p.extract_text() for p in pypdf.PdfReader(out).pages]
    control = pages[1]
    assert "Prepared A. Tester Test engineer 2026-02-02" in control
    assert "Checked C. Checker Independent checker —" in control
    assert "Approved D. Authority Chief engineer 2026-02-05" in control
    assert "A 2026-01-10 First issue A. Tester" in control
    assert "B 2026-02-03 Held-out runs extended to 60 % load A. Tester" in control
    assert "Revision C" in pages[0] and "Date 2026-02-03" in pages[0] and "EHSA-TR-0077 Rev. C" in pages[1]
    assert "EHSA-SPEC-100" in flat(pages) and "Primary flight-control EHSA specification D" in flat(pages)


def test_a_bad_document_file_is_one_line_exit_2(folders, tmp_path):
    doc = tmp_path / "doc.toml"
    doc.write_text('doc_number = "X"\nsignatures = 3\n')
    done = run_cli("report", str(folders["fit"]), "--out", str(tmp_path / "r.pdf"), "--document", str(doc))
    assert (done.returncode, done.stderr.strip()) == (2, f"error: {doc}: key signatures: unknown key")
    assert not (tmp_path / "r.pdf").exists()


# ------------------------------------------------------------------------ issue 20, part 1: corrections


def test_a_report_without_a_document_number_is_a_draft_on_every_page(folders, tmp_path):
    meta = ReportMeta(prepared=Signatory("A. Tester", "Test engineer"), checked=Signatory("C. Checker", "Checker"),
                      programme="Wide-body PFC retrofit")
    summary = build_report([folders["fit"]], tmp_path / "draft.pdf", meta=meta)
    reader = pypdf.PdfReader(tmp_path / "draft.pdf")
    assert summary.doc_number == "DRAFT"
    for page in reader.pages:
        assert "DRAFT - not for signature" in page.extract_text()
    assert "DRAFT: no document number given" in reader.pages[0].extract_text()
    # the PDF metadata comes from the document control options
    info = reader.metadata
    assert info.title == meta.title and info.author == "A. Tester, C. Checker"
    assert info.subject == ("DRAFT Rev. A: Wide-body PFC retrofit; unit part number EHSA-A350-P, serial number "
                            "SN-0042; requirements EHSA-RQ-DEFAULT Rev. A")


def test_the_pdf_metadata_names_the_numbered_document(report):
    _, reader, _, _ = report
    info = reader.metadata
    assert info.author == "A. Tester, C. Checker" and info.subject.startswith("EHSA-TR-0042 Rev. B: Wide-body")


HEX64 = re.compile(r"(?<![0-9a-f])[0-9a-f]{64}(?![0-9a-f])")


def test_digests_copied_from_the_text_layer_verify(report, folders):
    """Every SHA-256 in the extracted text (pypdf) is whole and names a real file: recompute and compare."""
    from bench_data.checksums import sha256_file

    _, reader, pages, out = report
    raw = "".join(p.extract_text() for p in reader.pages)
    for char in ("\u200b", "\u00ad", "\u200c", "\u200d", "\ufeff"):
        assert char not in raw, f"U+{ord(char):04X} in the text layer"
    found = set(HEX64.findall(raw))
    expected = {sha256_file(p) for f in folders.values() for p in f.rglob("*") if p.is_file()
                and p.name != "manifest.json"}
    inputs = {d: Path(n) for f in ("inspect", "fit") for n, d in
              json.loads((folders[f] / "manifest.json").read_text())["inputs"].items()}
    assert set(inputs) <= found  # every input digest is shown whole
    assert expected <= found  # and every file of every folder (the data index)
    for digest, path in inputs.items():
        assert sha256_file(path) == digest


@pytest.mark.skipif(subprocess.run(["which", "pdftotext"], capture_output=True).returncode != 0,
                    reason="pdftotext (poppler-utils) not installed")
def test_a_digest_copied_from_pdftotext_output_verifies(report, folders):
    from bench_data.checksums import sha256_file

    _, _, _, out = report
    text = subprocess.run(["pdftotext", "-layout", str(out), "-"], capture_output=True, text=True,
                          check=True).stdout
    manifest = json.loads((folders["fit"] / "manifest.json").read_text())
    for name in manifest["inputs"]:
        line = next(ln for ln in text.splitlines() if Path(name).name in ln and HEX64.search(ln))
        assert sha256_file(name) == HEX64.search(line).group(0)  # the digest as copied from the text


def test_no_text_leaves_its_table_cell(report, tmp_path):
    from report_examples import table_overflows

    _, _, _, out = report
    assert table_overflows(out) == []


def test_the_calibrated_parameters_are_shown_in_their_engineering_units(report):
    """The summary holds SI; without a recorded unit (the example fit has no estimates.parquet) each value is
    shown in the document's unit of its SI unit (m: mm, Pa: bar). Hand conversions of the example fit
    (tests/report_examples.py PARAMS; prior σ = half band / 2)."""
    _, _, pages, _ = report
    text = flat(pages)
    # spool_underlap: nominal 5e-6 m, σ 1e-6 m, estimate 5.6e-6 m, 95 % 5.3e-6 .. 5.9e-6 m
    assert "spool_underlap mm 0.005000 ± 0.001000 0.005600 [0.005300, 0.005900]" in text
    # bulk_modulus: 1.4e9 Pa = 14000 bar, σ 1e8 Pa = 1000 bar, estimate 1.32e9 Pa = 13200 bar
    assert "bulk_modulus bar 14000 ± 1000 13200 [12800, 13600]" in text
    # coulomb_friction: 800 N = 0.8 kN, σ 100 N; valve_discharge_coefficient dimensionless, unchanged
    assert "coulomb_friction kN 0.8000 ± 0.1000 0.7600 [0.7200, 0.8000]" in text
    assert "valve_discharge_coefficient 1 0.6100 ± 0.01500 0.6030 [0.5990, 0.6070]" in text
    assert "(engineering units)" in text and "(SI units)" not in text


def _fit_with_recorded_units(root: Path, summary: dict, units: dict[str, str]) -> Path:
    from bench_data.results import ResultFolder

    with ResultFolder(root / "fit", command="fit", kind="fit") as rf:
        rf.write_summary(summary)
        rf.write_table("estimates", {"parameter": list(units), "unit": list(units.values())})
    return root / "fit"


def test_a_parameter_is_shown_in_the_unit_its_fit_recorded(tmp_path):
    """A real fit records each parameter's engineering unit (estimates.parquet, from the parameter table):
    h_leak in um, bulk_modulus_ref in GPa; a recorded unit of another dimension is not used."""
    from report_examples import parameter_entry

    from reports.folders import load_folder
    from reports.sections.calibration import parameter_table

    params = [parameter_entry("h_leak", "m", 7.2e-6, 7.5e-6, 0.4e-6, 1.2e-6, "determined"),
              parameter_entry("bulk_modulus_ref", "Pa", 1.45e9, 1.25e9, 0.085e9, 0.15e9, "partly determined"),
              parameter_entry("spool_mass", "kg", 0.02, 0.021, 0.001, 0.004, "determined")]
    recorded = {"h_leak": "um", "bulk_modulus_ref": "GPa", "spool_mass": "bar"}
    folder = load_folder(_fit_with_recorded_units(tmp_path, {"parameters": params}, recorded))
    rows = {r[0]: r for r in parameter_table(folder).rows}
    # 7.2e-6 m = 7.2 um, σ = 1.2e-6 / 2 m = 0.6 um, estimate 7.5 um, 95 % 7.1 .. 7.9 um
    assert rows["h_leak"][1:5] == ("µm", "7.200 ± 0.6000", "7.500", "[7.100, 7.900]")
    # 1.45e9 Pa = 1.45 GPa, σ 0.075 GPa, estimate 1.25 GPa, 95 % 1.165 .. 1.335 GPa
    assert rows["bulk_modulus_ref"][1:5] == ("GPa", "1.450 ± 0.07500", "1.250", "[1.165, 1.335]")
    assert rows["spool_mass"][1:4] == ("kg", "0.02000 ± 0.002000", "0.02100")  # "bar" is no mass unit


def test_solver_warnings_and_lags_are_shown_in_engineering_units(tmp_path):
    from reports.folders import load_folder
    from reports.sections.calibration import identifiability_rows, solver_rows

    summary = {"parameters": [{"name": "h_leak", "unit": "m"}, {"name": "feedback_spring_stiffness",
                                                                  "unit": "N/m"}, {"name": "x", "unit": "V"}],
               "solver": {"status": "ok", "warnings": [
                   "h_leak: not determined by these runs (posterior std 1.18 prior std); the calibrated table "
                   "uses its nominal value, 7.2e-06",
                   "feedback_spring_stiffness: not determined; the calibrated table uses its nominal value, 17000",
                   "something else, 3"]},
               "identifiability": {"hac_lag_samples": 43, "condition_number": 193.4},
               "method": {"window": {"rate_hz": 100.0}}}
    folder = load_folder(_fit_with_recorded_units(tmp_path, summary, {"h_leak": "um",
                                                                      "feedback_spring_stiffness": "N/mm"}))
    warnings = dict(solver_rows(folder))["Warnings"]
    assert warnings == ("h_leak: not determined by these runs (posterior std 1.18 prior std); the calibrated "
                        "table uses its nominal value, 7.200 µm; feedback_spring_stiffness: not determined; the "
                        "calibrated table uses its nominal value, 17.00 N/mm; something else, 3")
    lag = dict(identifiability_rows(folder))["HAC lag"]
    assert lag == "43 samples (430.0 ms at 100.0 Hz)"  # 43 / 100 Hz


def test_the_overflow_check_finds_a_word_too_wide_for_its_cell(tmp_path):
    """The check itself can fail: a 60-character identifier in a narrow mono column crosses the border."""
    import datetime as dt

    from report_examples import table_overflows

    from reports.model import Document, Section, Table
    from reports.render import render_pdf

    table = Table("Narrow", ("A", "B"), (("x" * 60, "y"), ("short", "z")), widths=(0.3, 3), mono=(0,))
    doc = Document("T", "N-1", "A", dt.date(2026, 1, 1), (Section("generic", "Other results", (table,)),))
    (tmp_path / "t.pdf").write_bytes(render_pdf(doc))
    found = table_overflows(tmp_path / "t.pdf")
    assert found and all(("x" * 30) in w for _, w, _ in found)


def test_every_new_kind_of_failing_requirement_shows_in_the_document(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", CREATED)
    fit = make_fit(tmp_path / "fit", fail=("bound", "width", "holdout", "leakage"), figures=False)
    lin = make_linearize(tmp_path / "lin", phase_margin=49.0, figures=False)
    summary = build_report([fit, lin], tmp_path / "r.pdf", meta=META)
    pages = [p.extract_text() for p in pypdf.PdfReader(tmp_path / "r.pdf").pages]
    verdicts = _requirement_rows(pages, next_section="6 Calibration")
    assert verdicts == {"BEN-001": "OPEN", "CAL-001": "FAIL", "CAL-002": "PASS", "CAL-003": "FAIL",
                        "CAL-004": "FAIL", "CAL-005": "FAIL", "LIN-001": "FLAGGED", "LIN-002": "PASS"}
    assert (summary.failed, summary.flagged, summary.verdict) == (4, 1, "FAIL")
    text = flat(pages)
    section = text[text.rindex(" Deviations and anomalies "):text.rindex(" Conclusions ")]
    for ident in ("CAL-001", "CAL-003", "CAL-004", "CAL-005", "LIN-001"):
        assert section.count(ident) == 1, ident
    assert "Requirement flagged" in section and "inside the uncertainty ± 2.10 deg" in section
    assert "LIN-001 pass by less than their uncertainty: not demonstrated" in text


def test_runs_from_the_virtual_bench_are_said_to_be_simulated(tmp_path, monkeypatch):
    """The shipped reference campaign was written by the virtual bench (metadata `extra.virtual_bench`)."""
    monkeypatch.setenv("SOURCE_DATE_EPOCH", CREATED)
    reference = Path(__file__).resolve().parents[1] / "bench_data" / "reference"
    files = sorted(reference.glob("run_*.parquet"))[:3]
    inspect = make_bench_inspect(tmp_path / "inspect", files)
    build_report([inspect], tmp_path / "r.pdf", meta=META)
    pages = [p.extract_text() for p in pypdf.PdfReader(tmp_path / "r.pdf").pages]
    text = flat(pages)
    assert "Data source virtual bench (3 runs): simulated data, not recorded on the unit" in flat(pages[:1])
    sheet = flat([p for p in pages if "\n1 Summary sheet\n" in p])
    assert "3 run(s) from the virtual bench" in sheet
    bench = text[text.index(" Bench data Data source: 3 run(s) from the virtual bench"):]
    assert "not recorded on a physical unit" in bench
    assert "were recorded on the unit under test" not in text
    assert "Run Date File Supply" in bench  # the date column (these runs record none: "—")


def test_the_pdf_and_its_folder_follow_the_umask(folders, tmp_path):
    old = os.umask(0o027)
    try:
        build_report([folders["fit"]], tmp_path / "new" / "r.pdf", meta=META)
    finally:
        os.umask(old)
    assert (tmp_path / "new" / "r.pdf").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "new").stat().st_mode & 0o777 == 0o750


def test_a_checkers_dispositions_are_shown_and_the_conclusion_follows_them(folders, tmp_path, monkeypatch):
    import dataclasses

    from reports.build import _assemble
    from reports.sections.deviations import deviations

    ctx, _ = _assemble([folders["fit"]], None, META)
    items = sorted({row[2] for row in deviations(ctx)})
    partly = dataclasses.replace(META, dispositions=((items[0], "accepted: concession C-12"),))
    everything = dataclasses.replace(META, dispositions=tuple((i, f"accepted: concession for {i}") for i in items))
    texts = {}
    for name, meta in (("partly", partly), ("all", everything)):
        build_report([folders["fit"]], tmp_path / f"{name}.pdf", meta=meta)
        texts[name] = flat([p.extract_text() for p in pypdf.PdfReader(tmp_path / f"{name}.pdf").pages])
    assert "accepted: concession C-12" in texts["partly"] and "have no disposition yet" in texts["partly"]
    assert "have no disposition yet" not in texts["all"]
    # the requirement failures stand whatever the dispositions: no "every requirement is met"
    assert "Every requirement is met" not in texts["all"] and "does not meet CAL-003" in texts["all"]


def test_a_disposition_in_the_document_file_is_read(folders, tmp_path):
    doc = tmp_path / "doc.toml"
    doc.write_text('doc_number = "EHSA-TR-0099"\n[[disposition]]\nitem = "CAL-003"\n'
                   'disposition = "rejected: refit with wider bounds"\n')
    out = tmp_path / "r.pdf"
    done = run_cli("report", str(folders["fit"]), "--out", str(out), "--document", str(doc))
    assert done.returncode == 0, done.stderr
    text = flat([p.extract_text() for p in pypdf.PdfReader(out).pages])
    assert "rejected: refit with wider bounds" in text
