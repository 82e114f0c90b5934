"""Appendix: data index, every file of every result folder with its size and SHA-256, and the attachments."""

from __future__ import annotations

from bench_data.checksums import sha256_file
from reports.context import Context
from reports.model import Section, Table

KIND = "data_index"
ORDER = 90


def build(ctx: Context) -> Section:
    rows = tuple(
        (f.name, str(p.relative_to(f.path)), f"{p.stat().st_size:,}".replace(",", " "), sha256_file(p))
        for f in ctx.folders for p in f.files
    )
    table = Table("Data index: files of the result folders", ("Folder", "File", "Bytes", "SHA-256"), rows,
                  widths=(0.8, 1.5, 0.5, 3.6), mono=(1, 3), size="tiny", align=("left", "left", "right", "left"))
    attached = Table("Files attached to this PDF", ("Attachment", "Content"),
                     tuple((name, desc) for name, desc in ctx.attachments),
                     widths=(1.5, 3), mono=(0,), size="small")
    return Section(KIND, "Data index", (table, attached), part="appendix")
