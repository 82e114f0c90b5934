"""Scope, and the applicable and reference documents with their revisions."""

from __future__ import annotations

from reports.context import Context
from reports.model import DocumentRef, Paragraph, Section, Table

KIND = "scope"
ORDER = 22


def _table(caption: str, prefix: str, refs: tuple[DocumentRef, ...]) -> Table:
    """Documents numbered [A1], [A2] ... (applicable) or [R1] ... (reference)."""
    return Table(caption, ("Ref.", "Identifier", "Title", "Revision"),
                 tuple((f"[{prefix}{i}]", r.ident, r.title, r.revision) for i, r in enumerate(refs, 1)),
                 widths=(0.5, 1.5, 3.6, 0.9), size="small")


def build(ctx: Context) -> Section:
    req = ctx.requirement_set
    applicable = (
        DocumentRef(req.info.id, f"{req.info.title} (file {req.path.name}, SHA-256 {req.sha256[:16]}…)",
                    req.info.revision),
        DocumentRef("reports/SCHEMAS.md", "EHSA workbench result-folder schemas read by this report",
                    f"workbench {_workbench_versions(ctx)}"),
        *ctx.meta.applicable_documents,
    )
    return Section(KIND, "Scope and documents", (
        Paragraph(ctx.meta.scope),
        _table("Applicable documents", "A", applicable),
        _table("Reference documents", "R", ctx.meta.reference_documents),
    ))


def _workbench_versions(ctx: Context) -> str:
    versions = sorted({str((f.manifest.get("software") or {}).get("workbench", "—")) for f in ctx.folders})
    return ", ".join(versions)
