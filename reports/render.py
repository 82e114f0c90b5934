"""Rendering a `Document` to PDF/A-3b bytes with Typst.

The templates, the document as `data.json`, copies of the figures and the files to attach go into a temporary
compile root; Typst compiles with its built-in fonts only (no system fonts), so the same document gives the same
bytes on every machine.
"""

from __future__ import annotations

import datetime as _dt
import json
import re
import shutil
import tempfile
from pathlib import Path

from bench_data.errors import ComputationError
from reports.model import Document

TEMPLATES = Path(__file__).with_name("templates")
PDF_STANDARD = "a-3b"
_MIME = {".json": "application/json", ".toml": "application/toml", ".txt": "text/plain"}


def _stage(document: Document, root: Path) -> None:
    """Fill the compile root: templates, figures (renamed fig-NNN.ext), attachments, data.json."""
    shutil.copytree(TEMPLATES, root, dirs_exist_ok=True, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    names: dict[Path, str] = {}
    for i, figure in enumerate(document.figures(), 1):
        if figure.source not in names:
            names[figure.source] = f"fig-{i:03d}{figure.source.suffix.lower()}"
            shutil.copyfile(figure.source, root / names[figure.source])
    for name, source, _ in document.attachments:
        shutil.copyfile(source, root / name)
    data = document.to_json(names)
    for entry in data["attachments"]:
        entry["mime"] = _MIME.get(Path(entry["name"]).suffix, "application/octet-stream")
        entry["relationship"] = "data" if entry["name"].startswith("manifest-") else "source"
    (root / "data.json").write_text(json.dumps(data, ensure_ascii=False, sort_keys=True), encoding="utf-8")


def render_pdf(document: Document) -> bytes:
    """The document as PDF/A-3b bytes."""
    import typst

    with tempfile.TemporaryDirectory(prefix="ehsa-report-") as tmp:
        root = Path(tmp)
        _stage(document, root)
        when = _dt.datetime.combine(document.date, _dt.time(), tzinfo=_dt.UTC)
        try:
            return typst.compile(
                str(root / "main.typ"), root=str(root), font_paths=[], ignore_system_fonts=True,
                pdf_standards=[PDF_STANDARD], timestamp=int(when.timestamp()),
            )
        except typst.TypstError as err:
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise ComputationError(f"typst could not render the report: {first}") from err


def count_pages(pdf: bytes) -> int:
    """Pages of a PDF written by Typst (its page objects are uncompressed dictionaries)."""
    return len(re.findall(rb"/Type\s*/Page(?![a-zA-Z])", pdf))
