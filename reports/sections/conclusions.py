"""Conclusions: the verdict and what it rests on, in words."""

from __future__ import annotations

from reports.context import Context
from reports.model import Paragraph, Section
from reports.sections.deviations import open_deviations

KIND = "conclusions"
ORDER = 88


def build(ctx: Context) -> Section:
    counts = ctx.counts()
    part, serial = ctx.unit_identity()
    failed = [r.id for r in ctx.requirements if r.verdict == "FAIL"]
    open_ = [r.id for r in ctx.requirements if r.verdict == "OPEN"]
    flagged = [r.id for r in ctx.requirements if r.verdict == "FLAGGED"]
    undisposed = open_deviations(ctx)
    text = [
        f"Unit part number {part}, serial number {serial}: {len(ctx.requirements)} requirement(s) assessed, "
        f"{counts['PASS']} passed, {counts['FAIL']} failed, {counts['OPEN']} open, {counts['FLAGGED']} flagged. "
        f"Overall verdict: {ctx.verdict()}."
    ]
    if ctx.simulated_data():
        text.append("The bench data are simulated (virtual bench): the verdict shows the workbench's results on "
                    "those data, not the conformity of a physical unit.")
    if failed:
        text.append(f"The unit does not meet {', '.join(failed)}; see the deviations section for the values.")
    if flagged:
        text.append(f"{', '.join(flagged)} pass by less than their uncertainty: not demonstrated.")
    if open_:
        text.append(f"{', '.join(open_)} remain open: the result folders given hold no evidence for them.")
    if undisposed:
        text.append(f"{len(undisposed)} deviation(s) have no disposition yet; the document cannot be signed until "
                    "the checker has dispositioned each.")
    if not failed and not open_ and not flagged and not undisposed and ctx.requirements:
        text.append("Every requirement is met by the evidence recorded in this document, and every deviation "
                    "has been dispositioned.")
    text.append("This verdict is valid only for the software, configuration and input files identified in the "
                "configuration and traceability section.")
    return Section(KIND, "Conclusions", tuple(Paragraph(t) for t in text))
