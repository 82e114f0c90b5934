"""Document control: prepared / checked / approved with roles and dates, and the revision history."""

from __future__ import annotations

from reports.context import Context
from reports.model import MISSING, Revision, Section, Table

KIND = "control"
ORDER = 2


def build(ctx: Context) -> Section:
    meta = ctx.meta
    signatures = Table(
        "Approval of this document",
        ("Function", "Name", "Role", "Date", "Signature"),
        tuple(
            (function, s.name or MISSING, s.role or MISSING, s.date or default or MISSING, "")
            # The preparer issues the document on its date; checker and approver date their own signatures.
            for function, s, default in (("Prepared", meta.prepared, ctx.date.isoformat()),
                                         ("Checked", meta.checked, ""), ("Approved", meta.approved, ""))
        ),
        widths=(1, 1.6, 1.6, 1, 1.6), row_height=26,
    )
    revisions = meta.revisions or (
        Revision(meta.revision, ctx.date.isoformat(), "First issue", meta.prepared.name),
    )
    history = Table(
        "Revision history",
        ("Revision", "Date", "Description", "Author"),
        tuple((r.revision, r.date, r.description, r.author or MISSING) for r in revisions),
        widths=(0.8, 1, 3, 1.4),
    )
    return Section(KIND, "Document control", (signatures, history), part="front",
                   data={"classification": meta.classification})
