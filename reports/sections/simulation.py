"""Simulation (`simulate` folders): scenario, headline numbers and response figures."""

from __future__ import annotations

import dataclasses

from reports.context import Context
from reports.model import Block, Paragraph, Section
from reports.sections._common import folder_figures, folder_heading, kv_table, number_rows, paired_table

KIND = "simulation"
ORDER = 55
FOLDER_KINDS = ("simulate",)


def build(ctx: Context) -> Section | None:
    folders = ctx.of_kind(*FOLDER_KINDS)
    if not folders:
        return None
    blocks: list[Block] = [Paragraph(
        "Simulations of the EHSA model with the scenario, parameters and faults recorded in each folder's "
        "configuration; headline numbers as the folder's summary states them (the unit is in each name).")]
    for folder in folders:
        blocks += folder_heading(folder, folders)
        scalars = {k: v for k, v in folder.summary.items() if not isinstance(v, dict | list)}
        blocks.append(kv_table(f"Simulation summary of {folder.name}", number_rows(scalars),
                               head=("Quantity", "Value"), size="small"))
        for key, value in sorted(folder.summary.items()):
            if isinstance(value, dict) and value and key != "units":
                blocks.append(paired_table(f"{key.replace('_', ' ').capitalize()} of {folder.name}",
                                           number_rows(value)))
        scenario = folder.summary.get("scenario") or "scenario not recorded"
        duration = folder.summary.get("duration_s")
        run = f"{scenario} scenario" + (f", {duration:g} s" if isinstance(duration, int | float) else "")
        blocks += [dataclasses.replace(f, caption=f"{f.caption.removesuffix(f' ({folder.name})')}: {run} "
                                                  f"({folder.name})") for f in folder_figures(folder)]
    return Section(KIND, "Simulation", tuple(blocks))
