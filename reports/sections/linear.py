"""Linear analysis (`linearize` folders): operating point, valve coefficients, hydraulic mode, margins, poles,
sweeps (pressure gain vs leakage), and the Bode, pole and sweep figures."""

from __future__ import annotations

import math
from typing import Any

from reports.context import Context
from reports.folders import Folder
from reports.model import MISSING, Block, Paragraph, Section, Table
from reports.sections._common import folder_figures, folder_heading
from reports.units import as_number, fmt, fmt_percent, fmt_si

KIND = "linear"
ORDER = 70
FOLDER_KINDS = ("linearize",)

#: summary key -> (quantity, SI unit, engineering unit, factor SI -> engineering).
COEFFICIENTS = {
    "Kq": ("Valve flow gain", "m^2/s", "(L/min)/mm", 6e4 / 1e3),
    "Kc": ("Valve flow-pressure coefficient", "m^3/(s Pa)", "(L/min)/bar", 6e4 * 1e5),
    "Kp": ("Valve pressure gain Kq/Kc", "Pa/m", "bar/mm", 1e-5 / 1e3),
    "omega_h": ("Hydraulic natural frequency", "rad/s", "Hz", 1 / (2 * math.pi)),
    "zeta_h": ("Hydraulic damping ratio", "-", "-", 1.0),
}
#: margins key -> (quantity, unit).
MARGINS = {
    "gain_db": ("Gain margin", "dB"),
    "phase_deg": ("Phase margin", "deg"),
    "gain_crossover_rad_s": ("Gain crossover frequency", "rad/s"),
    "phase_crossover_rad_s": ("Phase crossover frequency", "rad/s"),
    "bandwidth_rad_s": ("Closed-loop bandwidth (-3 dB)", "rad/s"),
}
#: operating-point key -> (label, how to show it).
OPERATING_POINT = {
    "supply_pressure": ("Supply pressure", lambda v: fmt_si(v, "Pa")),
    "return_pressure": ("Return pressure", lambda v: fmt_si(v, "Pa")),
    "load_fraction": ("Load (fraction of stall)", fmt_percent),
    "load_force": ("Load force", lambda v: fmt_si(v, "N")),
    "stall_force": ("Stall force", lambda v: fmt_si(v, "N")),
    "position_command": ("Position command", lambda v: fmt_si(v, "m")),
    "rod_position": ("Rod position", lambda v: fmt_si(v, "m")),
    "leakage": ("Internal leakage", lambda v: fmt_si(v, "m^3/s")),
    "seal_gap": ("Seal gap", lambda v: fmt_si(v, "m")),
    "oil_temperature": ("Oil temperature", lambda v: fmt_si(v, "K")),
}


def _eng(value: Any, factor: float) -> str:
    number = as_number(value)
    return MISSING if number is None else fmt(number * factor)


def coefficient_table(folder: Folder) -> Table:
    s = folder.summary
    rows = tuple((quantity, key, fmt(s.get(key)), si, _eng(s.get(key), factor), eng)
                 for key, (quantity, si, eng, factor) in COEFFICIENTS.items())
    return Table(f"Valve coefficients and hydraulic mode at the operating point, {folder.name}",
                 ("Quantity", "Symbol", "Value (SI)", "SI unit", "Value", "Unit"), rows,
                 widths=(2.2, 0.7, 1, 1, 0.9, 0.9))


def margins_table(folder: Folder) -> Table:
    margins = folder.summary.get("margins") if isinstance(folder.summary.get("margins"), dict) else {}
    rows = tuple((label, fmt(margins.get(key)), unit) for key, (label, unit) in MARGINS.items())
    return Table(f"Stability margins of the position loop, {folder.name}", ("Quantity", "Value", "Unit"), rows,
                 widths=(2.2, 1, 0.8))


def operating_point_table(folder: Folder) -> Table | None:
    op = folder.summary.get("operating_point")
    if not isinstance(op, dict) or not op:
        return None
    rows = [(label, show(op.get(key))) for key, (label, show) in OPERATING_POINT.items() if key in op]
    rows += [(key, fmt(value)) for key, value in sorted(op.items()) if key not in OPERATING_POINT]
    return Table(f"Operating point (trim) of {folder.name}", ("Quantity", "Value"), tuple(rows), widths=(2, 1.5))


def poles_table(folder: Folder) -> Table | None:
    """Poles slowest first; a complex-conjugate pair is one row (imaginary part ±)."""
    poles = [(as_number(p.get("re")), as_number(p.get("im"))) for p in folder.summary.get("poles") or []
             if isinstance(p, dict)]
    poles = [(re_, im) for re_, im in poles if re_ is not None and im is not None and im >= 0]
    if not poles:
        return None
    rows = []
    for re_, im in sorted(poles, key=lambda p: (math.hypot(*p), p[1])):
        wn = math.hypot(re_, im)
        rows.append((fmt(re_), ("±" + fmt(im)) if im > 0 else "0", fmt(wn), fmt(-re_ / wn) if wn else MISSING))
    return Table(f"Poles of the linearised model, {folder.name} (conjugate pairs on one row, slowest first)",
                 ("Real (1/s)", "Imaginary (rad/s)", "Natural frequency (rad/s)", "Damping ratio"), tuple(rows),
                 size="small")


def sweep_table(folder: Folder) -> Table | None:
    sweep = [p for p in folder.summary.get("sweep") or [] if isinstance(p, dict)]
    if not sweep:
        return None
    variable = str(folder.summary.get("sweep_variable") or "value")
    unit = str(folder.summary.get("sweep_unit") or "")
    rows = []
    for point in sweep:
        margins = point.get("margins") if isinstance(point.get("margins"), dict) else {}
        rows.append((fmt_si(point.get("value"), unit) if unit else fmt(point.get("value")),
                     _eng(point.get("Kq"), COEFFICIENTS["Kq"][3]), _eng(point.get("Kc"), COEFFICIENTS["Kc"][3]),
                     _eng(point.get("Kp"), COEFFICIENTS["Kp"][3]), fmt(point.get("omega_h")),
                     fmt(point.get("zeta_h")), fmt(margins.get("gain_db")), fmt(margins.get("phase_deg")),
                     fmt(point.get("feature"))))
    return Table(f"Sweep of {variable} ({folder.name})",
                 (variable, "Kq (L/min)/mm", "Kc (L/min)/bar", "Kp bar/mm", "ωh rad/s", "ζh", "GM dB", "PM deg",
                  "Feature"), tuple(rows), size="tiny")


def build(ctx: Context) -> Section | None:
    folders = ctx.of_kind(*FOLDER_KINDS)
    if not folders:
        return None
    blocks: list[Block] = [Paragraph(
        "The nonlinear model is trimmed at the operating point and linearised (algebraic variables eliminated). "
        "Kq and Kc are the valve's flow gain and flow-pressure coefficient, Kp = Kq/Kc its pressure gain; the "
        "feature is the seed's leakage feature (spool RMS over pressure-drop RMS) from the linear model.")]
    for folder in folders:
        blocks += folder_heading(folder, folders)
        tables = (operating_point_table(folder), coefficient_table(folder), margins_table(folder),
                  poles_table(folder), sweep_table(folder))
        blocks += [t for t in tables if t is not None]
        blocks += folder_figures(folder, width="75%")
    return Section(KIND, "Linear analysis", tuple(blocks))
