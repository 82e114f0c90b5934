"""Contents, list of figures and list of tables (the template part builds them from the document itself)."""

from __future__ import annotations

from reports.context import Context
from reports.model import Section

KIND = "contents"
ORDER = 4


def build(ctx: Context) -> Section:
    return Section(KIND, "Contents", part="front")
