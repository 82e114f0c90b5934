"""The document file (`workbench report --document doc.toml`): what the result folders cannot know.

    title = "Calibration report, unit SN-0042"
    doc_number = "EHSA-TR-0042"
    revision = "B"
    date = 2026-01-15
    prepared = { name = "A. Tester", role = "Test engineer", date = 2026-01-14 }
    [[revision_history]]
    revision = "A"
    date = 2025-12-20
    description = "First issue"
    [[applicable]]
    ident = "EHSA-SPEC-100"
    title = "Actuator specification"
    revision = "D"

Every key is optional and unknown keys are errors; options on the command line override the file. The keys
are the fields of `ReportMeta` (signatories `prepared`, `checked`, `approved`; lists `revision_history`,
`applicable`, `reference`, the last replacing the built-in reference list; `disposition`, the checker's
disposition of a deviation: `[[disposition]] item = "CAL-003"  disposition = "accepted: ..."`, matched against
the deviation table's Item column).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from bench_data.errors import BadInputError
from bench_data.tomlfile import read_toml, validation_message
from reports.context import ReportMeta
from reports.model import DocumentRef, Revision, Signatory


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _Signatory(_Strict):
    name: str
    role: str | None = None
    date: _dt.date | None = None


class _Revision(_Strict):
    revision: str
    date: _dt.date
    description: str
    author: str = ""


class _Ref(_Strict):
    ident: str
    title: str
    revision: str = "—"


class _Disposition(_Strict):
    item: str
    disposition: str


class DocumentFile(_Strict):
    title: str | None = None
    doc_number: str | None = None
    revision: str | None = None
    date: _dt.date | None = None
    programme: str | None = None
    part_number: str | None = None
    serial_number: str | None = None
    classification: str | None = None
    objective: str | None = None
    scope: str | None = None
    prepared: _Signatory | None = None
    checked: _Signatory | None = None
    approved: _Signatory | None = None
    revision_history: list[_Revision] | None = None
    applicable: list[_Ref] | None = None
    reference: list[_Ref] | None = None
    disposition: list[_Disposition] | None = None


def _signatory(given: _Signatory | None, default: Signatory) -> Signatory | None:
    if given is None:
        return None
    return Signatory(given.name, given.role or default.role, given.date.isoformat() if given.date else "")


def _changes(doc: DocumentFile, base: ReportMeta) -> dict[str, Any]:
    scalars = ("title", "doc_number", "revision", "date", "programme", "part_number", "serial_number",
               "classification", "objective", "scope")
    changes: dict[str, Any] = {k: getattr(doc, k) for k in scalars if getattr(doc, k) is not None}
    for role in ("prepared", "checked", "approved"):
        signatory = _signatory(getattr(doc, role), getattr(base, role))
        if signatory is not None:
            changes[role] = signatory
    if doc.revision_history is not None:
        changes["revisions"] = tuple(Revision(r.revision, r.date.isoformat(), r.description, r.author)
                                     for r in doc.revision_history)
    if doc.applicable is not None:
        changes["applicable_documents"] = tuple(DocumentRef(r.ident, r.title, r.revision) for r in doc.applicable)
    if doc.disposition is not None:
        changes["dispositions"] = tuple((d.item, d.disposition) for d in doc.disposition)
    if doc.reference is not None:
        changes["reference_documents"] = tuple(DocumentRef(r.ident, r.title, r.revision) for r in doc.reference)
    return changes


def load_meta(path: str | Path, base: ReportMeta | None = None) -> ReportMeta:
    """`base` (default: the built-in defaults) with the document file's keys applied."""
    path = Path(path)
    base = base or ReportMeta()
    data = read_toml(path, what="document")
    try:
        doc = DocumentFile.model_validate(data)
    except ValidationError as err:
        raise BadInputError(path, validation_message(err)) from None
    return dataclasses.replace(base, **_changes(doc, base))
