"""Cover page: title, document number, revision, date, programme, item (part and serial number)."""

from __future__ import annotations

from reports.context import Context
from reports.model import Section

KIND = "cover"
ORDER = 0


def _source(ctx: Context) -> str:
    found = ctx.provenance()
    if not found:
        return "not stated in the result folders"
    text = ", ".join(f"{k} ({len(v)} runs)" for k, v in found.items())
    return text + (": simulated data, not recorded on the unit" if ctx.simulated_data() else "")


def build(ctx: Context) -> Section:
    part, serial = ctx.unit_identity()
    meta = ctx.meta
    return Section(KIND, "Cover", part="front", data={
        "title": meta.title,
        "doc_number": ctx.doc_number,
        "revision": meta.revision,
        "date": ctx.date.isoformat(),
        "programme": meta.programme,
        "part_number": part,
        "serial_number": serial,
        "classification": meta.classification,
        "kinds": sorted({f.kind for f in ctx.folders}),
        "data_source": _source(ctx),
        "draft": ctx.meta.doc_number is None,
    })
