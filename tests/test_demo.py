"""The main job end to end: `workbench demo --quick` on the shipped reference campaign."""

import json

import pytest
from pypdf import PdfReader

from workbench.cli import main


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "out"
    import contextlib
    import io

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        rc = main(["-q", "demo", "--quick", "--out", str(out), "--json"])
    return rc, out, json.loads(buffer.getvalue())


@pytest.mark.slow
def test_demo_writes_every_stage_folder_and_the_report(demo):
    rc, out, payload = demo
    assert rc == 0
    for stage in ("inspect", "fit", "linearize"):
        assert (out / stage / "manifest.json").is_file()
        assert json.loads((out / stage / "summary.json").read_text())["kind"] in (
            "bench-inspect", "fit", "linearize")
    assert payload["report"] == str(out / "report.pdf")
    assert set(payload["stages"]) == {"inspect", "fit", "linearize", "report"}


@pytest.mark.slow
def test_demo_headline_figures_come_from_the_stage_folders(demo):
    _, out, payload = demo
    headline = payload["headline"]
    inspect = json.loads((out / "inspect" / "summary.json").read_text())
    fit = json.loads((out / "fit" / "summary.json").read_text())
    lin = json.loads((out / "linearize" / "summary.json").read_text())
    assert headline["runs inspected"] == len(inspect["runs"]) == 4
    assert headline["runs valid"] == 4
    assert headline["parameters estimated"] == len(fit["parameters"])
    assert headline["pressure gain Kp (bar/mm)"] == pytest.approx(lin["Kp"] * 1e-8)
    assert headline["phase margin (deg)"] == lin["margins"]["phase_deg"]
    rod = [v["fit"]["rod_position"] for v in fit["validation"]]
    assert headline["worst held-out fit, rod position (%)"] == min(rod)


@pytest.mark.slow
def test_demo_report_holds_calibration_and_linear_sections(demo):
    _, out, payload = demo
    reader = PdfReader(out / "report.pdf")
    text = "\n".join(page.extract_text() for page in reader.pages)
    assert len(reader.pages) == payload["headline"]["report pages"]
    for heading in ("Calibration", "Linear analysis", "Results versus requirements"):
        assert heading in text
    attached = set(reader.attachments)
    assert sum(name.startswith("manifest-") for name in attached) == 3
