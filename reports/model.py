"""The document model: plain frozen dataclasses, built from result folders and handed to the Typst template.

A `Document` is a sequence of `Section`s; a section is a heading plus `Block`s (paragraphs, tables, figures,
listings, sub-headings). Sections are built by the modules of `reports.sections`; each section kind has one
template part `reports/templates/parts/<kind>.typ` that lays its blocks out. Nothing here knows about Typst
except that the whole document serialises to plain JSON (`Document.to_json`).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

#: "—" is what a table shows for a value the result folders do not hold.
MISSING = "—"

#: PASS, FAIL, OPEN (no evidence in the folders given) or FLAGGED (passes by less than its uncertainty).
Verdict = Literal["PASS", "FAIL", "OPEN", "FLAGGED"]


@dataclass(frozen=True)
class Paragraph:
    text: str
    type: str = "paragraph"


@dataclass(frozen=True)
class Heading:
    """A sub-heading inside a section (level 2 or 3; the section title itself is level 1)."""

    text: str
    level: int = 2
    type: str = "heading"


@dataclass(frozen=True)
class Table:
    """A captioned, numbered table. Cells are already formatted strings; lines after a cell's first are notes.

    `verdict_column` marks a column whose PASS/FAIL/OPEN cells are coloured; `shades` (same shape as `rows`,
    values in [-1, 1] or None) colours numeric cells as a heat map (correlation matrices); `mono` sets the
    listed columns in a monospace font (hashes, paths); `widths` are relative column widths; `size` the type
    size (tiny for wide tables).
    """

    caption: str
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    widths: tuple[float, ...] | None = None
    align: tuple[str, ...] | None = None
    verdict_column: int | None = None
    shades: tuple[tuple[float | None, ...], ...] | None = None
    mono: tuple[int, ...] = ()
    size: Literal["normal", "small", "tiny"] = "normal"
    row_height: float | None = None  # pt, body rows (room to sign); None: as the content needs
    type: str = "table"

    def __post_init__(self) -> None:
        width = len(self.columns)
        for row in self.rows:
            if len(row) != width:
                raise ValueError(f"table {self.caption!r}: row {row!r} has {len(row)} cells, expected {width}")


@dataclass(frozen=True)
class Figure:
    """A captioned, numbered figure from a result folder (`source` is the SVG or PNG file on disk)."""

    caption: str
    source: Path
    width: str = "85%"
    type: str = "figure"


@dataclass(frozen=True)
class Listing:
    """Verbatim text (a configuration, a solver log) in a monospace block."""

    text: str
    title: str = ""
    type: str = "listing"


Block = Paragraph | Heading | Table | Figure | Listing


@dataclass(frozen=True)
class Section:
    """One numbered section (or front-matter page, or appendix) of the document.

    `kind` names the builder module and the template part; `part` places it in the front matter (unnumbered),
    the body (1, 2, ...) or the appendices (A, B, ...); `data` carries what a custom layout (the cover, the
    document control page) needs beyond blocks.
    """

    kind: str
    title: str
    blocks: tuple[Block, ...] = ()
    part: Literal["front", "body", "appendix"] = "body"
    data: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Signatory:
    name: str
    role: str
    date: str = ""  # ISO date of signature; empty until signed


@dataclass(frozen=True)
class Revision:
    revision: str
    date: str
    description: str
    author: str = ""


@dataclass(frozen=True)
class DocumentRef:
    """An applicable or reference document: identifier, title and revision (or edition)."""

    ident: str
    title: str
    revision: str = MISSING


@dataclass(frozen=True)
class RequirementResult:
    """One row of the results-vs-requirements table, already evaluated."""

    id: str
    text: str
    limit: str
    value: str
    margin: str
    uncertainty: str
    verdict: Verdict
    source: str  # the summary paths the value was read from (the requirements file's `source`)
    note: str = ""
    evidence: str = ""  # in words: the result folders read ("from fit folder fit")


@dataclass(frozen=True)
class Document:
    title: str
    doc_number: str
    revision: str
    date: _dt.date
    sections: tuple[Section, ...]
    attachments: tuple[tuple[str, Path, str], ...] = ()  # (name in the PDF, file on disk, description)
    author: str = ""
    keywords: tuple[str, ...] = ()
    classification: str = ""
    subject: str = ""
    draft: bool = False  # no document number given: DRAFT on every page

    def tables(self) -> list[Table]:
        return [b for s in self.sections for b in s.blocks if isinstance(b, Table)]

    def figures(self) -> list[Figure]:
        return [b for s in self.sections for b in s.blocks if isinstance(b, Figure)]

    def to_json(self, figure_names: dict[Path, str]) -> dict[str, Any]:
        """Plain JSON for the template; figures refer to their copies (`figure_names`) in the compile root."""

        def block(b: Block) -> dict[str, Any]:
            out = dataclasses.asdict(b)
            if isinstance(b, Figure):
                out["source"] = figure_names[b.source]
            return out

        return {
            "title": self.title,
            "doc_number": self.doc_number,
            "revision": self.revision,
            "author": self.author,
            "keywords": list(self.keywords),
            "classification": self.classification,
            "subject": self.subject,
            "draft": self.draft,
            "date": {"year": self.date.year, "month": self.date.month, "day": self.date.day,
                     "iso": self.date.isoformat()},
            "attachments": [{"name": name, "description": desc} for name, _, desc in self.attachments],
            "sections": [
                {"kind": s.kind, "title": s.title, "part": s.part, "data": s.data,
                 "blocks": [block(b) for b in s.blocks]}
                for s in self.sections
            ],
        }
