"""`build_report`: result folders in, a PDF/A-3b certification-style document out (`workbench report`)."""

from __future__ import annotations

import datetime as _dt
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from bench_data.atomic import write_bytes_atomic
from bench_data.errors import BadInputError
from reports.context import Context, ReportMeta
from reports.evidence import verify_folder
from reports.folders import MANIFEST, Folder, load_folders
from reports.model import MISSING, Document, Verdict
from reports.render import count_pages, render_pdf
from reports.requirements import DEFAULT_REQUIREMENTS, RequirementSet, evaluate, load_requirements
from reports.schemas import check_summary
from reports.sections import build_sections


@dataclass(frozen=True)
class ReportSummary:
    """What `build_report` wrote: the headline of the document, serialisable to JSON (`--json`)."""

    out: Path
    doc_number: str
    revision: str
    date: str
    pages: int
    sections: tuple[str, ...]
    tables: int
    figures: int
    verdict: Verdict
    passed: int
    failed: int
    open: int
    flagged: int
    attachments: tuple[str, ...]
    sha256: str
    bytes: int


def document_date(folders: Sequence[Folder]) -> _dt.date:
    """The newest `created` date of the manifests: the same inputs always give the same document date."""
    dates = []
    for folder in folders:
        created = folder.manifest.get("created")
        if created is None:
            continue
        try:
            dates.append(_dt.datetime.fromisoformat(created).date())
        except ValueError:
            raise BadInputError(folder.path / MANIFEST, f"key 'created' is not an ISO date: '{created}'") from None
    if not dates:
        raise BadInputError(folders[0].path / MANIFEST, "no 'created' date in any manifest; give the date")
    return max(dates)


def _attachments(folders: Sequence[Folder], requirements: RequirementSet) -> tuple[tuple[str, Path, str], ...]:
    """Every folder's manifest (numbered, so folders of the same name stay distinct) and the requirements.

    PDF/A-3 relationship (reports.render): manifests are "data" the traceability tables are drawn from, the
    requirements file is the "source" of the verdicts.
    """
    files = [
        (f"manifest-{i:02d}-{f.name}.json", f.path / MANIFEST, f"manifest of result folder {f.name} ({f.kind})")
        for i, f in enumerate(folders, 1)
    ]
    files.append(("requirements.toml", requirements.path,
                  f"requirements {requirements.info.id} revision {requirements.info.revision}"))
    return tuple(files)


def _assemble(result_dirs: Sequence[str | Path], requirements: str | Path | None,
              meta: ReportMeta | None, allow_modified: bool = False) -> tuple[Context, Document]:
    meta = meta or ReportMeta()
    folders = load_folders(list(result_dirs))
    evidence = []
    for folder in folders:
        evidence += verify_folder(folder, allow_modified=allow_modified)
        check_summary(folder)
    req = load_requirements(requirements if requirements is not None else DEFAULT_REQUIREMENTS)
    attachments = _attachments(folders, req)
    ctx = Context(
        folders=folders, meta=meta, requirements=evaluate(req, folders), requirement_set=req,
        date=meta.date or document_date(folders),
        attachments=tuple((name, desc) for name, _, desc in attachments), evidence=tuple(evidence),
    )
    part, serial = ctx.unit_identity()
    signed = [s.name for s in (meta.prepared, meta.checked, meta.approved) if s.name and s.name != MISSING]
    subject = (f"{ctx.doc_number} Rev. {meta.revision}: {meta.programme}; unit part number {part}, serial number "
               f"{serial}; requirements {req.info.id} Rev. {req.info.revision}")
    return ctx, Document(
        title=meta.title, doc_number=ctx.doc_number, revision=meta.revision, date=ctx.date,
        sections=build_sections(ctx), attachments=attachments, author=", ".join(signed) or "EHSA workbench",
        keywords=("EHSA", *sorted({f.kind for f in folders})), classification=meta.classification,
        subject=subject, draft=meta.doc_number is None,
    )


def build_document(result_dirs: Sequence[str | Path], requirements: str | Path | None = None,
                   meta: ReportMeta | None = None, *, allow_modified: bool = False) -> Document:
    """The document model of the report on `result_dirs` (all inputs read and checked here)."""
    return _assemble(result_dirs, requirements, meta, allow_modified)[1]


def build_report(result_dirs: Sequence[str | Path], out: str | Path, requirements: str | Path | None = None,
                 meta: ReportMeta | None = None, *, allow_modified: bool = False) -> ReportSummary:
    """Render the report on `result_dirs` to `out` (PDF/A-3b, written atomically).

    `requirements` is a TOML file (default: `reports/requirements_default.toml`); `meta` holds what the folders
    cannot know (document number, signatories, ...). Bad folders or requirements raise `BadInputError` before
    anything is written. Every file and input a folder's manifest lists is verified against its SHA-256
    (`reports.evidence`); a modified or missing one is a `BadInputError`, unless `allow_modified`: then the
    document lists each as a deviation, on the summary sheet and under deviations and anomalies.
    """
    out = Path(out)
    if out.exists() and out.is_dir():
        raise BadInputError(out, "is a directory (give the PDF file to write)")
    ctx, document = _assemble(result_dirs, requirements, meta, allow_modified)
    pdf = render_pdf(document)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(out, pdf)
    counts = ctx.counts()
    return ReportSummary(
        out=out, doc_number=document.doc_number, revision=document.revision, date=document.date.isoformat(),
        pages=count_pages(pdf), sections=tuple(s.title for s in document.sections), tables=len(document.tables()),
        figures=len(document.figures()), verdict=ctx.verdict(), passed=counts["PASS"],
        failed=counts["FAIL"], open=counts["OPEN"], flagged=counts["FLAGGED"],
        attachments=tuple(a[0] for a in document.attachments),
        sha256=hashlib.sha256(pdf).hexdigest(), bytes=len(pdf),
    )
