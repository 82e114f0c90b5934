"""Other results: folders of a kind no section handles yet (their headline numbers and figures)."""

from __future__ import annotations

from reports.context import Context
from reports.model import Block, Heading, Paragraph, Section
from reports.sections._common import folder_figures, kv_table, number_rows

KIND = "generic"
ORDER = 80


def handled_kinds() -> set[str]:
    """Folder kinds some section module declares in its FOLDER_KINDS."""
    from reports.sections import section_kinds

    return {k for kind in section_kinds() for k in kind.folder_kinds}


def build(ctx: Context) -> Section | None:
    handled = handled_kinds()
    folders = [f for f in ctx.folders if f.kind not in handled]
    if not folders:
        return None
    blocks: list[Block] = [Paragraph(
        "Result folders of kinds this report has no dedicated section for; their headline numbers and figures "
        "are reproduced as recorded.")]
    for folder in folders:
        blocks.append(Heading(f"Result folder {folder.name} ({folder.kind})"))
        blocks.append(kv_table(f"Summary of {folder.name}", number_rows(folder.summary),
                               head=("Quantity", "Value"), size="small"))
        blocks += folder_figures(folder)
    return Section(KIND, "Other results", tuple(blocks))
