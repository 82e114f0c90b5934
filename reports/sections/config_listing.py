"""Appendix: configuration listing, each result folder's manifest (configuration, software, inputs) verbatim."""

from __future__ import annotations

from reports.context import Context
from reports.model import Listing, Paragraph, Section
from reports.sections._common import listing_text

KIND = "config_listing"
ORDER = 92


def build(ctx: Context) -> Section:
    blocks = [Paragraph("The manifest of each result folder as recorded (also attached to this PDF).")]
    blocks += [Listing(listing_text(f.manifest), f"{f.name}/manifest.json") for f in ctx.folders]
    return Section(KIND, "Configuration listing", tuple(blocks), part="appendix")
