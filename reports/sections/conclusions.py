"""Conclusions: the verdict and what it rests on, in words."""

from __future__ import annotations

from reports.context import Context
from reports.model import Paragraph, Section

KIND = "conclusions"
ORDER = 88


def build(ctx: Context) -> Section:
    counts = ctx.counts()
    part, serial = ctx.unit_identity()
    failed = [r.id for r in ctx.requirements if r.verdict == "FAIL"]
    open_ = [r.id for r in ctx.requirements if r.verdict == "OPEN"]
    text = [
        f"Unit part number {part}, serial number {serial}: {len(ctx.requirements)} requirement(s) assessed, "
        f"{counts['PASS']} passed, {counts['FAIL']} failed, {counts['OPEN']} open. Overall verdict: "
        f"{ctx.verdict()}."
    ]
    if failed:
        text.append(f"The unit does not meet {', '.join(failed)}; see the deviations section for the values.")
    if open_:
        text.append(f"{', '.join(open_)} remain open: the result folders given hold no evidence for them.")
    if not failed and not open_ and ctx.requirements:
        text.append("Every requirement is met by the evidence recorded in this document.")
    text.append("This verdict is valid only for the software, configuration and input files identified in the "
                "configuration and traceability section.")
    return Section(KIND, "Conclusions", tuple(Paragraph(t) for t in text))
