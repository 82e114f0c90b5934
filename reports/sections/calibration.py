"""Calibration (`fit` folders): parameters with prior, posterior interval, data share, determination and the
value used, correlation map, validation table, leakage check, fit overlays and the solver log."""

from __future__ import annotations

import re
from typing import Any

from reports.context import Context
from reports.folders import Folder
from reports.model import MISSING, Block, Listing, Paragraph, Section, Table
from reports.sections._common import folder_figures, folder_section, kv_table
from reports.units import as_number, fmt, in_unit, parameter_unit, unit_label

KIND = "calibration"
ORDER = 60
FOLDER_KINDS = ("fit",)

SOLVER_LOG_LINES = 60  # the tail of the solver log shown in the document (the whole log is in the folder)


def in_band(param: dict[str, Any]) -> str:
    """PASS/FAIL of the estimate against its tolerance band, "—" when either is not known."""
    value, low, high = (as_number(param.get(k)) for k in ("estimate", "tolerance_low", "tolerance_high"))
    if value is None or low is None or high is None:
        return MISSING
    return "PASS" if low <= value <= high else "FAIL"


def _interval(low: Any, high: Any) -> str:
    if as_number(low) is None or as_number(high) is None:
        return MISSING
    return f"[{fmt(low)}, {fmt(high)}]"


def _share(value: Any) -> str:
    v = as_number(value)
    return MISSING if v is None else f"{100.0 * v:.0f} %".replace("-", "−")


def recorded_units(folder: Folder) -> dict[str, str]:
    """parameter -> engineering unit, as the fit recorded them in estimates.parquet (from the model's parameter
    table); empty when the folder has no such table."""
    from bench_data.results import read_table

    path = folder.file("estimates.parquet")
    if path is None:
        return {}
    table = read_table(path)
    if not {"parameter", "unit"} <= set(table.columns):
        return {}
    return {str(n): str(u) for n, u in zip(table["parameter"], table["unit"], strict=True) if isinstance(u, str)}


def shown_parameter(p: dict[str, Any], recorded: dict[str, str] | None = None) -> dict[str, Any]:
    """A `parameters` entry of a fit summary with its values in the parameter's display unit
    (`reports.units.parameter_unit`) and that unit under "unit"; σ fields converted as differences."""
    si = str(p.get("unit") or "")
    unit = parameter_unit(str(p.get("name", "")), si, recorded) if si else si
    shown = dict(p, unit=unit)
    for key in ("nominal", "estimate", "ci95_low", "ci95_high", "used_value", "tolerance_low", "tolerance_high",
                "bound_low", "bound_high"):
        shown[key] = in_unit(p.get(key), si, unit)
    for key in ("prior_std", "std"):
        shown[key] = in_unit(p.get(key), si, unit, difference=True)
    return shown


def _prior(p: dict[str, Any]) -> str:
    if as_number(p.get("nominal")) is None or as_number(p.get("prior_std")) is None:
        return MISSING
    return f"{fmt(p.get('nominal'))} ± {fmt(p.get('prior_std'))}"


def _used(p: dict[str, Any]) -> str:
    used, est, nom = (as_number(p.get(k)) for k in ("used_value", "estimate", "nominal"))
    if used is None:
        return MISSING
    if used == est:
        return "estimate"
    return "nominal" if used == nom else fmt(used)


def parameter_table(folder: Folder) -> Table | None:
    """Prior (nominal ± production tolerance), posterior (estimate, 95 % interval, std ratio, data share), the
    classification and the value the calibrated table holds, per estimated parameter, each in its display unit
    (the engineering unit of the parameter table)."""
    params = [p for p in folder.summary.get("parameters") or [] if isinstance(p, dict)]
    if not params:
        return None
    recorded = recorded_units(folder)
    rows = []
    for si in params:
        p = shown_parameter(si, recorded)
        rows.append((str(p.get("name", MISSING)), unit_label(str(p.get("unit") or MISSING)), _prior(p),
                     fmt(p.get("estimate")), _interval(p.get("ci95_low"), p.get("ci95_high")),
                     fmt(p.get("std_ratio"), 2), _share(p.get("data_share")),
                     str(p.get("determination") or MISSING), _used(p), in_band(si)))
    return Table(f"Calibrated parameters of {folder.name} (engineering units): prior, posterior, what the runs "
                 "determined",
                 ("Parameter", "Unit", "Prior: nominal ± σ", "Posterior estimate", "95 % interval",
                  "σ post/prior", "Data share", "Determination", "Value used", "In band"), tuple(rows),
                 widths=(1.5, 0.6, 1.2, 0.9, 1.5, 0.6, 0.6, 0.9, 0.7, 0.5), mono=(0,), verdict_column=9,
                 size="tiny")


def correlation_table(folder: Folder) -> Table | None:
    """The correlation matrix (Parquet: one column per parameter, rows in the same order) as a heat map."""
    name = folder.summary.get("correlation") or "correlation.parquet"
    path = folder.file(str(name))
    if path is None:
        return None
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    names = [c for c in table.column_names if c not in ("parameter", "name")]
    matrix = [table.column(c).to_pylist() for c in names]  # column-major
    size = len(names)
    labels = [f"P{i}" for i in range(1, size + 1)]
    rows, shades = [], []
    for i in range(size):
        values = [as_number(matrix[j][i]) if i < len(matrix[j]) else None for j in range(size)]
        rows.append((f"{labels[i]} {names[i]}", *(MISSING if v is None else f"{v:.2f}".replace("-", "−")
                                                  for v in values)))
        shades.append((None, *values))
    return Table(f"Parameter correlation matrix of {folder.name}", ("Parameter", *labels), tuple(rows),
                 widths=(2.2, *([1] * size)), shades=tuple(shades), mono=(0,), size="tiny")


def validation_table(folder: Folder) -> Table | None:
    entries = [v for v in folder.summary.get("validation") or [] if isinstance(v, dict)]
    if not entries:
        return None
    channels: list[str] = []
    for entry in entries:
        for ch in entry.get("fit") or {}:
            if ch not in channels:
                channels.append(ch)
    rows = tuple(
        (str(entry.get("run", MISSING)), *(fmt((entry.get("fit") or {}).get(ch), 4) for ch in channels))
        for entry in entries
    )
    return Table(f"Validation on the held-out runs: NRMSE fit per channel in % ({folder.name})",
                 ("Run", *channels), rows, mono=(0,), size="small")


def runs_table(folder: Folder) -> Table | None:
    runs = [r for r in folder.summary.get("runs") or [] if isinstance(r, dict)]
    if not runs:
        return None
    rows = tuple((str(r.get("id", MISSING)), str(r.get("role", MISSING)), str(r.get("reason") or MISSING))
                 for r in runs)
    return Table(f"Runs used by {folder.name}", ("Run", "Role", "Remark"), rows, widths=(1.4, 0.8, 3), mono=(0,),
                 size="small")


def _lpm(value: Any) -> str:
    number = as_number(value)
    return MISSING if number is None else fmt(number * 6e4)  # m^3/s -> L/min


def leakage_table(folder: Folder) -> Table | None:
    entries = [e for e in folder.summary.get("leakage") or [] if isinstance(e, dict)]
    if not entries:
        return None
    rows = []
    for e in entries:
        est, meter = as_number(e.get("estimated_flow_270bar")), as_number(e.get("flowmeter"))
        coefficient = as_number(e.get("leak_coefficient"))
        rows.append((str(e.get("run", MISSING)), _lpm(est), _lpm(e.get("estimated_flow_270bar_u95")), _lpm(meter),
                     _lpm(e.get("flowmeter_u95")), MISSING if est is None or meter is None else _lpm(est - meter),
                     MISSING if coefficient is None else fmt(coefficient * 1e6)))
    return Table(f"Leakage at 270 bar pressure drop, estimate against the flowmeter ({folder.name})",
                 ("Run", "Estimated (L/min)", "U95 (L/min)", "Flowmeter (L/min)", "U95 (L/min)",
                  "Difference (L/min)", "Cd·A (mm²)"), tuple(rows), mono=(0,), size="small")


#: Labels of the fit summary's `solver` and `identifiability` entries (reports/SCHEMAS.md); others as named.
SOLVER_LABELS = {
    "name": "Method", "status": "Status", "converged": "Converged", "iterations": "Iterations",
    "cost": "Final cost (weighted squared residuals, dimensionless)", "warnings": "Warnings",
}
IDENTIFIABILITY_LABELS = {
    "rank": "Rank of the sensitivity matrix", "n_parameters": "Parameters estimated",
    "condition_number": "Condition number (scaled sensitivities)", "hac_lag_samples": "HAC lag",
    "determined": "Determined", "partly_determined": "Partly determined", "not_determined": "Not determined",
}
_NOMINAL_VALUE = re.compile(r"^(?P<name>[A-Za-z_][A-Za-z0-9_]*): (?P<text>.*nominal value), (?P<value>\S+)$")


def shown_warning(text: str, params: dict[str, dict[str, Any]], recorded: dict[str, str] | None = None) -> str:
    """A solver warning with the SI value it ends on ("...its nominal value, 7.2e-06") in the parameter's
    display unit ("...its nominal value, 7.200 µm"); other warnings unchanged."""
    match = _NOMINAL_VALUE.match(text)
    p = params.get(match["name"]) if match else None
    number = as_number(float(match["value"])) if match and _is_float(match["value"]) else None
    if p is None or number is None:
        return text
    si = str(p.get("unit") or "")
    unit = parameter_unit(match["name"], si, recorded)
    label = unit_label(unit)
    shown = fmt(in_unit(number, si, unit)) + ("" if label == "1" else f" {label}")
    return f"{match['name']}: {match['text']}, {shown}"


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def solver_rows(folder: Folder) -> list[tuple[str, Any]]:
    """(label, value) rows of the solver outcome, its warnings' values in engineering units."""
    solver = folder.summary.get("solver")
    if not isinstance(solver, dict):
        return []
    params = {str(p.get("name")): p for p in folder.summary.get("parameters") or [] if isinstance(p, dict)}
    recorded = recorded_units(folder)
    rows = []
    for key, value in sorted(solver.items()):
        if isinstance(value, list):
            value = "; ".join(shown_warning(str(v), params, recorded) for v in value) or "none"
        rows.append((SOLVER_LABELS.get(key, key), value))
    return rows


def identifiability_rows(folder: Folder) -> list[tuple[str, Any]]:
    """(label, value) rows of the identifiability entry; the HAC lag also in ms at the fit's sample rate."""
    ident = folder.summary.get("identifiability")
    if not isinstance(ident, dict):
        return []
    method = folder.summary.get("method") if isinstance(folder.summary.get("method"), dict) else {}
    window = method.get("window") if isinstance(method.get("window"), dict) else {}
    rate = as_number(window.get("rate_hz"))
    rows = []
    for key, value in sorted(ident.items()):
        if key == "hac_lag_samples" and as_number(value) is not None:
            at = f" ({fmt(1e3 * value / rate)} ms at {fmt(rate)} Hz)" if rate else ""
            value = f"{fmt(value)} samples{at}"
        rows.append((IDENTIFIABILITY_LABELS.get(key, key), value))
    return rows


def solver_blocks(folder: Folder) -> list[Block]:
    blocks: list[Block] = []
    solver = solver_rows(folder)
    if solver:
        blocks.append(kv_table(f"Solver outcome of {folder.name}", solver, size="small"))
    ident = identifiability_rows(folder)
    if ident:
        blocks.append(kv_table(f"Identifiability of {folder.name}", ident, size="small"))
    log = folder.file(str(folder.summary.get("solver_log") or "solver.log"))
    if log is not None:
        lines = log.read_text(encoding="utf-8", errors="replace").splitlines()
        shown = lines[-SOLVER_LOG_LINES:]
        blocks.append(Listing("\n".join(shown), f"Solver log of {folder.name} ({log.name}, last {len(shown)} of "
                                                f"{len(lines)} lines)"))
    return blocks


def _intro(folder: Folder) -> Paragraph:
    params = [p for p in folder.summary.get("parameters") or [] if isinstance(p, dict)]
    counts = {k: sum(1 for p in params if p.get("determination") == k)
              for k in ("determined", "partly determined", "not determined")}
    status = (folder.summary.get("solver") or {}).get("status", MISSING) if isinstance(
        folder.summary.get("solver"), dict) else MISSING
    return Paragraph(
        f"{len(params)} parameter(s) estimated: {counts['determined']} determined, {counts['partly determined']} "
        f"partly determined and {counts['not determined']} not determined by the runs used; solver status: "
        f"{status}. The prior is the production tolerance (nominal ± 1 σ); the estimate is the posterior mode and "
        "the interval the 95 % posterior interval, the unestimated toleranced parameters and the sensor gains "
        "included as nuisance uncertainty. A parameter is determined when its posterior σ is at most half its "
        "prior σ; the data share is 1 − posterior variance / prior variance. \"Value used\" is what "
        "calibrated.toml holds; the tolerance band of \"In band\" is nominal ± 3 σ.")


def build(ctx: Context) -> Section | None:
    return folder_section(ctx, KIND, "Calibration", FOLDER_KINDS, None, (
        _intro, parameter_table, runs_table, correlation_table, validation_table, leakage_table, folder_figures,
        solver_blocks))
