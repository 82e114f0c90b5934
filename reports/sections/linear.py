"""Linear analysis (`linearize` folders): operating point, valve coefficients, hydraulic mode, margins, poles,
sweeps (pressure gain vs leakage), and the Bode, pole and sweep figures."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from reports.context import Context
from reports.folders import Folder
from reports.model import MISSING, Block, Section, Table
from reports.sections._common import folder_figures, folder_section
from reports.units import as_number, fmt, fmt_percent, fmt_si

KIND = "linear"
ORDER = 70
FOLDER_KINDS = ("linearize",)

HZ = 1 / (2 * math.pi)  # rad/s -> Hz: the document's one frequency unit
#: summary key -> (quantity, symbol, engineering unit, factor SI -> engineering).
COEFFICIENTS = {
    "Kq": ("Valve flow gain", "Kq", "(L/min)/mm", 6e4 / 1e3),
    "Kc": ("Valve flow-pressure coefficient", "Kc", "(L/min)/bar", 6e4 * 1e5),
    "Kp": ("Valve pressure gain Kq/Kc", "Kp", "bar/mm", 1e-5 / 1e3),
    "Kp_system": ("Pressure gain, rod blocked, leakage included", "Kp,sys", "bar/mm", 1e-5 / 1e3),
    "omega_h": ("Hydraulic natural frequency (lightly damped pole pair)", "fh", "Hz", HZ),
    "zeta_h": ("Hydraulic damping ratio (the same pole pair)", "ζh", "1", 1.0),
    "omega_h_rigid": ("Rigid-link formula sqrt(Kh/m), for comparison only", "fh,rigid", "Hz", HZ),
}
#: margins key -> (quantity, unit, factor to it, key of its U95 in `margins`).
MARGINS = {
    "gain_db": ("Gain margin", "dB", 1.0, "gain_db_u95"),
    "phase_deg": ("Phase margin", "deg", 1.0, "phase_deg_u95"),
    "gain_crossover_rad_s": ("Gain crossover frequency", "Hz", HZ, None),
    "phase_crossover_rad_s": ("Phase crossover frequency", "Hz", HZ, None),
    "bandwidth_rad_s": ("Closed-loop bandwidth (-3 dB)", "Hz", HZ, None),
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
    "leakage": ("Internal leakage at 270 bar", lambda v: fmt_si(v, "m^3/s")),
    "seal_gap": ("Seal gap", lambda v: fmt_si(v, "m")),
    "oil_temperature": ("Oil temperature", lambda v: fmt_si(v, "K")),
}


def _eng(value: Any, factor: float) -> str:
    number = as_number(value)
    return MISSING if number is None else fmt(number * factor)


def _pm(value: Any, u95: Any, factor: float) -> tuple[str, str]:
    """(value, ± U95) in the engineering unit; "—" for a U that was not propagated."""
    u = as_number(u95)
    return _eng(value, factor), (MISSING if u is None else "± " + fmt(u * factor, 2))


def operating_point_text(folder: Folder) -> str:
    """The operating point in a few words, for captions: "345 bar, 30 % load, 0 L/min leakage"."""
    op = folder.summary.get("operating_point")
    if not isinstance(op, dict):
        return "operating point not recorded"
    parts = []
    if as_number(op.get("supply_pressure")) is not None:
        parts.append(fmt_si(op["supply_pressure"], "Pa", 3))
    if as_number(op.get("load_fraction")) is not None:
        parts.append(f"{fmt_percent(op['load_fraction'])} load")
    if as_number(op.get("leakage")) is not None:  # to 0.01 L/min: a trim at "no leakage" leaks ~1e-7 L/min
        lpm = as_number(op["leakage"]) * 6e4  # m^3/s -> L/min
        parts.append(f"{fmt(round(lpm, 2), 3)} L/min leakage")
    if as_number(op.get("oil_temperature")) is not None:
        parts.append(fmt_si(op["oil_temperature"], "K", 3))
    return ", ".join(parts) or "operating point not recorded"


def _u95(folder: Folder) -> dict[str, Any]:
    u = folder.summary.get("u95")
    return u if isinstance(u, dict) else {}


def coefficient_table(folder: Folder) -> Table:
    s = folder.summary
    u95 = _u95(folder)
    rows = []
    for key, (quantity, symbol, eng, factor) in COEFFICIENTS.items():
        if key not in s and key in ("Kp_system", "omega_h_rigid"):
            continue
        value, u = _pm(s.get(key), u95.get(key), factor)
        rows.append((quantity, symbol, value, u, eng))
    return Table(f"Valve coefficients and hydraulic mode at {operating_point_text(folder)} ({folder.name})",
                 ("Quantity", "Symbol", "Value", "U95", "Unit"), tuple(rows), widths=(3, 0.8, 0.9, 0.9, 0.9))


def margins_table(folder: Folder) -> Table:
    margins = folder.summary.get("margins") if isinstance(folder.summary.get("margins"), dict) else {}
    rows = []
    for key, (label, unit, factor, u_key) in MARGINS.items():
        value, u = _pm(margins.get(key), margins.get(u_key) if u_key else None, factor)
        rows.append((label, value, u, unit))
    return Table(f"Stability margins of the position loop at {operating_point_text(folder)} ({folder.name})",
                 ("Quantity", "Value", "U95", "Unit"), tuple(rows), widths=(2.2, 1, 0.9, 0.8))


def operating_point_table(folder: Folder) -> Table | None:
    op = folder.summary.get("operating_point")
    if not isinstance(op, dict) or not op:
        return None
    rows = [(label, show(op.get(key))) for key, (label, show) in OPERATING_POINT.items() if key in op]
    rows += [(key, fmt(value)) for key, value in sorted(op.items()) if key not in OPERATING_POINT]
    return Table(f"Operating point (trim) of {folder.name}", ("Quantity", "Value"), tuple(rows), widths=(2, 1.5))


def poles_table(folder: Folder) -> Table | None:
    """Poles slowest first; a complex-conjugate pair is one row (frequencies in Hz)."""
    poles = [(as_number(p.get("re")), as_number(p.get("im"))) for p in folder.summary.get("poles") or []
             if isinstance(p, dict)]
    poles = [(re_, im) for re_, im in poles if re_ is not None and im is not None and im >= 0]
    if not poles:
        return None
    rows = []
    for re_, im in sorted(poles, key=lambda p: (math.hypot(*p), p[1])):
        wn = math.hypot(re_, im)
        rows.append((fmt(wn * HZ), fmt(-re_ / wn, 3) if wn else MISSING, ("±" + fmt(im * HZ)) if im > 0 else "0",
                     fmt(re_)))
    return Table(f"Closed-loop poles at {operating_point_text(folder)} ({folder.name}), slowest first",
                 ("Natural frequency (Hz)", "Damping ratio", "Damped frequency (Hz)",
                                        "Real part (1/s)"), tuple(rows), size="small")


def sweep_table(folder: Folder) -> Table | None:
    sweep = [p for p in folder.summary.get("sweep") or [] if isinstance(p, dict)]
    if not sweep:
        return None
    variable = str(folder.summary.get("sweep_variable") or "value")
    unit = str(folder.summary.get("sweep_unit") or "")
    rows = []
    for point in sweep:
        margins = point.get("margins") if isinstance(point.get("margins"), dict) else {}
        u95 = point.get("u95") if isinstance(point.get("u95"), dict) else {}
        gm, gm_u = _pm(margins.get("gain_db"), margins.get("gain_db_u95"), 1.0)
        pm, pm_u = _pm(margins.get("phase_deg"), margins.get("phase_deg_u95"), 1.0)
        fh, fh_u = _pm(point.get("omega_h"), u95.get("omega_h"), HZ)
        rows.append((fmt_si(point.get("value"), unit) if unit else fmt(point.get("value")),
                     _eng(point.get("Kq"), COEFFICIENTS["Kq"][3]), _eng(point.get("Kc"), COEFFICIENTS["Kc"][3]),
                     _eng(point.get("Kp"), COEFFICIENTS["Kp"][3]), _joined(fh, fh_u),
                     fmt(point.get("zeta_h"), 3), _joined(gm, gm_u), _joined(pm, pm_u)))
    return Table(f"Sweep of {variable.replace('_', ' ')} from {operating_point_text(folder)} ({folder.name})",
                 (variable.replace("_", " "), "Kq (L/min)/mm", "Kc (L/min)/bar", "Kp bar/mm", "fh Hz", "ζh",
                  "GM dB", "PM deg"), tuple(rows), size="tiny")


def _joined(value: str, u: str) -> str:
    return value if u == MISSING else f"{value} {u}"


def _figures(folder: Folder) -> list[Block]:
    """The folder's figures, each caption naming the operating point."""
    where = operating_point_text(folder)
    return [dataclasses.replace(f, caption=f"{f.caption.removesuffix(f' ({folder.name})')} at {where} "
                                           f"({folder.name})") for f in folder_figures(folder, width="75%")]


INTRO = (
    "The nonlinear model is trimmed at the operating point and linearised (algebraic variables eliminated). "
    "Kq and Kc are the valve's flow gain and flow-pressure coefficient, Kp = Kq/Kc its pressure gain "
    "(Merritt 1967). The hydraulic natural frequency fh and damping ratio ζh are those of one pole pair, the "
    "lowest lightly damped pair of spool to rod velocity; the rigid-link formula sqrt(Kh/m) is shown beside "
    "it for comparison only. U95 is the expanded uncertainty (95 %) propagated from the calibrated "
    "parameters' covariance by first-order sensitivities; \"—\" where the folder records none. "
    "Frequencies are in Hz throughout.")


def build(ctx: Context) -> Section | None:
    return folder_section(ctx, KIND, "Linear analysis", FOLDER_KINDS, INTRO, (
        operating_point_table, coefficient_table, margins_table, poles_table, sweep_table, _figures))
