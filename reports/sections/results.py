"""Results versus requirements: id, text, limit, value, margin, uncertainty and PASS/FAIL/OPEN per requirement."""

from __future__ import annotations

from reports.context import Context
from reports.model import Paragraph, Section, Table

KIND = "results"
ORDER = 40


def build(ctx: Context) -> Section:
    req = ctx.requirement_set
    counts = ctx.counts()
    intro = Paragraph(
        f"Requirements from {req.info.id} revision {req.info.revision} ({req.path.name}). A requirement is OPEN "
        f"when the result folders given hold no value for it, FLAGGED when it passes by less than its "
        f"uncertainty (not demonstrated, so not passed). Verdict: {counts['PASS']} passed, {counts['FAIL']} "
        f"failed, {counts['OPEN']} open, {counts['FLAGGED']} flagged; overall {ctx.verdict()}.")
    table = Table(
        "Results versus requirements",
        ("ID", "Requirement", "Limit", "Value", "Margin", "Uncertainty", "Verdict"),
        tuple(
            (r.id, r.text + (f"\n{r.evidence}" if r.evidence else "") + (f"\n{r.note}" if r.note else ""),
             r.limit, r.value,
             r.margin, r.uncertainty, r.verdict)
            for r in ctx.requirements
        ),
        widths=(0.7, 2.8, 1, 1.2, 0.9, 1.1, 0.7), verdict_column=6, size="small",
    )
    return Section(KIND, "Results versus requirements", (intro, table))
