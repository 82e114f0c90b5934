"""Simulation (`simulate` folders): scenario, headline numbers and response figures."""

from __future__ import annotations

from reports.context import Context
from reports.model import Block, Paragraph, Section
from reports.sections._common import folder_figures, folder_heading, kv_table, number_rows

KIND = "simulation"
ORDER = 55
FOLDER_KINDS = ("simulate",)


def build(ctx: Context) -> Section | None:
    folders = ctx.of_kind(*FOLDER_KINDS)
    if not folders:
        return None
    blocks: list[Block] = [Paragraph(
        "Simulations of the EHSA model with the scenario, parameters and faults recorded in each folder's "
        "configuration; headline numbers in SI units as the folder's summary states them.")]
    for folder in folders:
        blocks += folder_heading(folder, folders)
        rows = number_rows(folder.summary, skip=("kind", "units"))
        blocks.append(kv_table(f"Simulation summary of {folder.name}", rows, head=("Quantity", "Value"),
                               size="small"))
        blocks += folder_figures(folder)
    return Section(KIND, "Simulation", tuple(blocks))
