"""Summary sheet: objective, overall verdict, counts of requirements passed / failed / open."""

from __future__ import annotations

from reports.context import Context
from reports.model import Paragraph, Section, Table

KIND = "summary_sheet"
ORDER = 20


def build(ctx: Context) -> Section:
    counts = ctx.counts()
    verdict = ctx.verdict()
    part, serial = ctx.unit_identity()
    overview = Table(
        "Summary of results",
        ("Item", "Value"),
        (
            ("Overall verdict", verdict),
            ("Requirements assessed", str(len(ctx.requirements))),
            ("Passed", str(counts["PASS"])),
            ("Failed", str(counts["FAIL"])),
            ("Open (no evidence in the result folders given)", str(counts["OPEN"])),
            ("Flagged (margin inside its uncertainty)", str(counts["FLAGGED"])),
            ("Unit under test (part / serial)", f"{part} / {serial}"),
            ("Data source", ctx.provenance_text().removeprefix("Data source: ")),
            ("Result folders", ", ".join(f.label for f in ctx.folders)),
            ("Evidence (SHA-256 of every file and input)",
             f"NOT VERIFIED: {len(ctx.evidence)} file(s) modified or missing" if ctx.evidence else "verified"),
        ),
        widths=(1.4, 2), verdict_column=1,
    )
    verdicts = Table(
        "Requirement verdicts at a glance",
        ("ID", "Requirement", "Verdict"),
        tuple((r.id, r.text, r.verdict) for r in ctx.requirements),
        widths=(0.8, 4, 0.8), verdict_column=2, size="small",
    )
    blocks = (Paragraph(ctx.meta.objective), overview, verdicts)
    if ctx.evidence:
        folders = sorted({e.folder for e in ctx.evidence})
        blocks = (Paragraph(
            f"WARNING - UNVERIFIED EVIDENCE: {len(ctx.evidence)} file(s) of the result folder(s) "
            f"{', '.join(folders)} are missing or do not match the SHA-256 recorded in their manifests (the "
            "report was built with modified evidence allowed). The verdicts below rest on data that may have been "
            "changed after it was produced; see the deviations and anomalies section."), *blocks)
    return Section(KIND, "Summary sheet", blocks,
                   data={"verdict": verdict, "counts": counts})
