"""Certification-style PDF reports rendered with Typst from result folders.

    from reports import build_report, ReportMeta
    summary = build_report(["out/inspect", "out/fit"], "report.pdf", meta=ReportMeta(doc_number="EHSA-TR-0042"))

`reports` reads result folders from disk (manifest, summary, Parquet, figures) and never imports the solvers.
The document model is in `reports.model`, the section kinds in `reports.sections`, the templates in
`reports/templates/`, the summary fields read in `reports/SCHEMAS.md`.
"""

from reports.build import ReportSummary, build_document, build_report
from reports.context import ReportMeta
from reports.meta import load_meta
from reports.model import DocumentRef, Revision, Signatory

__all__ = ["DocumentRef", "ReportMeta", "ReportSummary", "Revision", "Signatory", "build_document",
           "build_report", "load_meta"]
