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
            ("Unit under test (part / serial)", f"{part} / {serial}"),
            ("Result folders", ", ".join(f.label for f in ctx.folders)),
        ),
        widths=(1.4, 2), verdict_column=1,
    )
    verdicts = Table(
        "Requirement verdicts at a glance",
        ("ID", "Requirement", "Verdict"),
        tuple((r.id, r.text, r.verdict) for r in ctx.requirements),
        widths=(0.8, 4, 0.8), verdict_column=2, size="small",
    )
    return Section(KIND, "Summary sheet", (Paragraph(ctx.meta.objective), overview, verdicts),
                   data={"verdict": verdict, "counts": counts})
