"""Design of experiments (`doe` folders): the factors and the design table, and the analysis that fits the
design: main effects and two-factor interactions (factorial and explicit designs), the quadratic response surface
(central composite and Box-Behnken designs) or Sobol indices (space-filling designs).

The report reads `sweep.json`, `points.parquet` and `summary.json` of the folder and computes the analysis with
the same functions as `workbench doe analyze` (`workbench.doe.analysis`). After `workbench doe analyze` the
folder's manifest lists its `analysis/` subfolder (verified like every other file), and the section also shows
the analysis figures there (main effects, interactions, response surface, Sobol indices).
"""

from __future__ import annotations

import json
from typing import Any

from reports.context import Context
from reports.folders import Folder
from reports.model import MISSING, Block, Figure, Paragraph, Section, Table
from reports.sections._common import folder_section
from reports.units import ENGINEERING, as_number, fmt, unit_label

KIND = "doe"
ORDER = 76
FOLDER_KINDS = ("doe",)

#: Design points shown in the design table (the whole table is points.parquet of the folder).
MAX_POINTS = 40
_SKIP = ("point", "status", "error", "attempts", "key")


def _unit(si: str) -> tuple[str, float]:
    """The display unit of a response (workbench.doe.responses.DISPLAY_UNITS, else reports.units.ENGINEERING)."""
    from workbench.doe.responses import DISPLAY_UNITS

    if si in DISPLAY_UNITS:
        return DISPLAY_UNITS[si]
    eng, factor, _ = ENGINEERING.get(si, (si, 1.0, 0.0))
    return eng, factor


def _eng(value: Any, si: str) -> str:
    number = as_number(value)
    return MISSING if number is None else fmt(number * _unit(si)[1])


def _sweep(folder: Folder) -> dict[str, Any] | None:
    path = folder.file("sweep.json")
    if path is None:
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        from bench_data.errors import BadInputError

        raise BadInputError(path, "not a JSON sweep description") from None
    return data if isinstance(data, dict) else None


def _responses(folder: Folder, table: Any, factors: list[str]) -> list[str]:
    listed = folder.summary.get("responses")
    if isinstance(listed, dict) and listed:
        return [r for r in listed if r in table.columns]
    return [c for c in table.columns if c not in _SKIP and c not in factors and not
            (c.endswith("_si") and c[:-3] in factors)]


def _response_unit(folder: Folder, response: str) -> str:
    info = (folder.summary.get("responses") or {}).get(response)
    return str(info.get("unit") or "") if isinstance(info, dict) else ""


def factor_table(folder: Folder, sweep: dict[str, Any]) -> Table:
    rows = []
    for f in sweep.get("factors") or []:
        levels = ", ".join(fmt(v) for v in f.get("levels") or [])
        rows.append((str(f.get("name")), unit_label(str(f.get("unit") or MISSING)), fmt(f.get("low")),
                     fmt(f.get("high")),
                     levels or MISSING, str(f.get("kind") or MISSING)))
    return Table(f"Factors of {folder.name}", ("Factor", "Unit", "Low", "High", "Levels", "Kind"), tuple(rows),
                 mono=(0,), widths=(2, 0.9, 0.7, 0.7, 1.2, 0.9), size="small")


def design_table(folder: Folder, table: Any, factors: list[str], responses: list[str]) -> Table:
    shown = table.head(MAX_POINTS)
    heads = [*factors, *(f"{r} ({_unit(_response_unit(folder, r))[0]})" if _response_unit(folder, r) else r
                         for r in responses)]
    rows = []
    for _, row in shown.iterrows():
        rows.append((fmt(row.get("point")), *(fmt(row[f]) for f in factors),
                     *(_eng(row[r], _response_unit(folder, r)) for r in responses), str(row.get("status", ""))))
    more = "" if len(table) <= MAX_POINTS else f", the first {MAX_POINTS} of {len(table)} points"
    return Table(f"Design table of {folder.name} (factors in their units{more})", ("Point", *heads, "Status"),
                 tuple(rows), size="tiny")


def analysis_blocks(folder: Folder, sweep: dict[str, Any], table: Any, response: str) -> list[Block]:
    """The analysis of one response that fits the design (module docstring)."""
    from bench_data.errors import BadInputError
    from workbench.doe.analysis import factorial_effects, main_effects, response_surface, sobol_indices
    from workbench.doe.designs import SPACE_FILLING

    design = sweep.get("design") or {}
    kind = str(design.get("type", ""))
    all_factors = [f for f in sweep.get("factors") or []]
    numeric = [f["name"] for f in all_factors if f.get("kind") != "scenario" or f.get("target") != "scenario"]
    spans = {f["name"]: (f["low"], f["high"]) for f in all_factors
             if f.get("low") is not None and f.get("high") is not None}
    unit = _response_unit(folder, response)
    eng_unit, factor = _unit(unit)
    label = f"{response} ({eng_unit})" if unit else response
    import numpy as np

    finite = int(np.isfinite(np.asarray(table[response], dtype=float)).sum())
    if finite == 0:
        return [Paragraph(f"{response}: no finite value in {folder.name}; nothing to analyse.")]
    blocks: list[Block] = []
    try:
        if kind in SPACE_FILLING:
            rows = sobol_indices(table, numeric, response, kind, design.get("n"))
            blocks.append(Table(
                f"Sobol indices of {response}, {folder.name} "
                f"({'Saltelli' if kind == 'saltelli' else 'given-data'} estimator; ST only from a Saltelli "
                "design)",
                ("Factor", "First order S1", "Total ST"),
                tuple((r["factor"], fmt(r["S1"], 3), fmt(r["ST"], 3)) for r in rows), mono=(0,), size="small"))
            return blocks
        me = main_effects(table, [f["name"] for f in all_factors], response)
        blocks.append(Table(f"Main effects on {label}, {folder.name}: mean response at each level",
                            ("Factor", "Level", f"Mean {label}", "Points"),
                            tuple((r["factor"], fmt(r["level"]), fmt(r["mean"] * factor), str(r["count"]))
                                  for r in me), mono=(0,), size="small"))
        if len(numeric) >= 2:
            lm = factorial_effects(table, numeric, response, spans)
            effects = lm.effects()
            blocks.append(Table(
                f"Effects on {label} (high minus low, coded -1..+1) and two-factor interactions, {folder.name}; "
                f"R² {fmt(lm.r2, 4)}", ("Term", f"Effect {label}"),
                tuple((str(term), fmt(value * factor)) for term, value in effects.items()), mono=(0,),
                size="small"))
        if kind in ("ccd", "box-behnken"):
            rs = response_surface(table, numeric, response, spans)
            coefficients = dict(zip(rs.model.terms, rs.model.coefficients, strict=True))
            blocks.append(Table(
                f"Quadratic response surface of {label} in coded units, {folder.name}; R² {fmt(rs.model.r2, 4)}",
                ("Term", "Coefficient"), tuple((t, fmt(c * factor)) for t, c in coefficients.items()), mono=(0,),
                size="small"))
            where = ", ".join(f"{k} {fmt(v)}" for k, v in (rs.stationary or {}).items()) or MISSING
            blocks.append(Paragraph(f"Stationary point of {response} ({rs.kind}): {where}; value "
                                    f"{fmt(None if rs.stationary_value is None else rs.stationary_value * factor)}"
                                    f" {eng_unit}."))
    except BadInputError as err:
        blocks.append(Paragraph(f"{response}: not analysed ({err.what})."))
    return blocks


def intro(folder: Folder, sweep: dict[str, Any]) -> Paragraph:
    s = folder.summary
    design = sweep.get("design") or {}
    setup = sweep.get("setup") or {}
    scenario = f", scenario {setup['scenario']}" if isinstance(setup, dict) and setup.get("scenario") else ""
    return Paragraph(
        f"{folder.name}: sweep \"{s.get('name', MISSING)}\", design {design.get('type', MISSING)} of "
        f"{fmt(s.get('points'))} points over {len(sweep.get('factors') or [])} factors{scenario}; "
        f"{fmt(s.get('done'))} done, {fmt(s.get('failed'))} failed.")


def folder_blocks(folder: Folder) -> list[Block]:
    """Everything the section shows of one folder: the design and the analysis of each response."""
    from bench_data.results import read_table

    sweep = _sweep(folder)
    path = folder.file("points.parquet")
    if sweep is None or path is None:
        recorded = ", ".join(f"{k} {fmt(v)}" for k, v in sorted(folder.summary.items())
                             if isinstance(v, int | float | str) and k != "kind")
        return [Paragraph(f"{folder.name}: no sweep.json or points.parquet; only its summary is recorded: "
                          f"{recorded}.")]
    table = read_table(path)
    factors = [str(f.get("name")) for f in sweep.get("factors") or [] if f.get("name") in table.columns]
    responses = _responses(folder, table, factors)
    blocks: list[Block] = [intro(folder, sweep), factor_table(folder, sweep),
                           design_table(folder, table, factors, responses)]
    for response in responses:
        blocks += analysis_blocks(folder, sweep, table, response)
        blocks += analysis_figures(folder, response)
    return blocks


#: Figures `workbench doe analyze` writes to analysis/ (workbench.doe.analysis) -> caption, per response.
ANALYSIS_FIGURES = {
    "main_effects": "Main effects on {response}: mean response at each factor level",
    "interactions": "Two-factor interactions of {response}",
    "surface": "Quadratic response surface of {response} over the first two factors",
    "sobol": "Sobol indices of {response}",
}


def analysis_figures(folder: Folder, response: str) -> list[Figure]:
    """The figures of the folder's analysis/ for `response` (present after `workbench doe analyze`)."""
    out = []
    for stem, caption in ANALYSIS_FIGURES.items():
        path = folder.figure(f"analysis/{stem}_{response}")
        if path is not None:
            out.append(Figure(f"{caption.format(response=response)} ({folder.name}, workbench doe analyze)", path,
                              "70%"))
    return out


INTRO = ("Design-of-experiment sweeps of the model on the sweep engine: each point one evaluation of the model "
         "with the factors set as the design gives them.")


def build(ctx: Context) -> Section | None:
    return folder_section(ctx, KIND, "Design of experiments", FOLDER_KINDS, INTRO, (folder_blocks,))
