"""Numbers for people: SI values shown in engineering units, with a fixed number of significant digits.

Result folders hold SI values; the document shows bar, mm, L/min, mA and degC where the channel vocabulary
(`bench_data.channels`) does, a model parameter in the engineering unit its fit recorded from the parameter
table (`parameter_unit`: µm, GPa, kN/mm, ...), and SI elsewhere. Formatting is deterministic (no locale), and a
value that is not there is shown as "—".
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from reports.model import MISSING

#: SI unit -> (engineering unit, factor, offset): eng = SI * factor + offset.
ENGINEERING: dict[str, tuple[str, float, float]] = {
    "Pa": ("bar", 1e-5, 0.0),
    "m": ("mm", 1e3, 0.0),
    "m^3/s": ("L/min", 6e4, 0.0),
    "A": ("mA", 1e3, 0.0),
    "N": ("kN", 1e-3, 0.0),
    "K": ("degC", 1.0, -273.15),
    "s": ("s", 1.0, 0.0),
    "Hz": ("Hz", 1.0, 0.0),
    "V": ("V", 1.0, 0.0),
}


def as_number(value: Any) -> float | None:
    """A finite or infinite float from a JSON value ("inf"/"-inf" strings allowed), else None (NaN too)."""
    if isinstance(value, bool) or value is None:
        return None
    if isinstance(value, int | float):
        return None if math.isnan(value) else float(value)
    if isinstance(value, str) and value.strip().lower() in ("inf", "+inf", "-inf", "infinity", "-infinity"):
        return -math.inf if value.strip().startswith("-") else math.inf
    return None


def fmt(value: Any, digits: int = 4) -> str:
    """A number with `digits` significant digits (plain or scientific), a string as is, None as "—"."""
    if value is None or value == "":
        return MISSING
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value).replace("-", "−")
    number = as_number(value)
    if number is None:
        return MISSING if isinstance(value, float) else str(value)  # NaN: not available
    if math.isinf(number):
        return "∞" if number > 0 else "−∞"
    if number == 0:
        return "0"
    magnitude = math.floor(math.log10(abs(number)))
    if -3 <= magnitude < 6:
        decimals = max(digits - 1 - magnitude, 0)
        text = f"{number:.{decimals}f}"
    else:
        text = f"{number:.{digits - 1}e}".replace("e-0", "e-").replace("e+0", "e").replace("e+", "e")
    return text.replace("-", "−")


def to_engineering(value: Any, si_unit: str) -> tuple[float | None, str]:
    """(value in the engineering unit, that unit) for a SI value; unknown units pass through unchanged."""
    number = as_number(value)
    eng, factor, offset = ENGINEERING.get(si_unit, (si_unit, 1.0, 0.0))
    if number is None:
        return None, eng
    return number * factor + offset, eng


def fmt_si(value: Any, si_unit: str, digits: int = 4) -> str:
    """A SI value shown in its engineering unit, with the unit: `fmt_si(3.45e7, "Pa") == "345.0 bar"`."""
    number, unit = to_engineering(value, si_unit)
    if number is None:
        return fmt(value, digits)
    return f"{fmt(number, digits)} {unit}".strip()


def fmt_percent(fraction: Any) -> str:
    """A fraction as a percentage to 0.1 %, trailing zeros dropped: 0.85 -> "85 %", 0.925 -> "92.5 %"."""
    number = as_number(fraction)
    if number is None:
        return MISSING
    return f"{100 * number:.1f}".rstrip("0").rstrip(".").replace("-", "−") + " %"


#: How the document writes the pint spellings of engineering units (the parameter table's `eng_unit`).
UNIT_LABELS = {"degC": "°C", "dimensionless": "1", "ohm": "Ω"}


def unit_label(unit: str) -> str:
    """A pint unit spelling as the document writes it: `unit_label("N*s/m") == "N·s/m"`, "um/bar" -> "µm/bar"."""
    import re

    text = re.sub(r"(?<![A-Za-z])u(?=[A-Za-z])", "µ", UNIT_LABELS.get(unit, unit))  # the micro prefix
    return text.replace("*", "·").replace("^2", "²").replace("^3", "³")


def parameter_unit(name: str, si_unit: str, recorded: Mapping[str, str] | None = None) -> str:
    """The display unit (pint spelling) of a model parameter: the engineering unit `recorded` for it (a fit
    folder's estimates.parquet, written from the model's parameter table: µm, GPa, kN/mm, ...) when that unit
    converts from `si_unit`, else the engineering unit of `si_unit` (ENGINEERING), else `si_unit` itself."""
    unit = (recorded or {}).get(name)
    if unit:
        try:
            in_unit(1.0, si_unit, unit)
        except Exception:  # pint's errors for an unknown unit or a dimension clash: not a unit to show it in
            pass
        else:
            return unit
    return ENGINEERING.get(si_unit, (si_unit, 1.0, 0.0))[0]


def in_unit(value: Any, si_unit: str, unit: str, *, difference: bool = False) -> float | None:
    """A SI value (or, with `difference`, a SI difference such as a standard deviation: no offset) in `unit`,
    converted by `bench_data.units`; None for a value that is not a number."""
    from bench_data.units import convert, convert_difference

    number = as_number(value)
    if number is None or unit == si_unit:
        return number
    if math.isinf(number):
        return number
    return (convert_difference if difference else convert)(number, si_unit, unit)


#: The Table-1 features' SI units (phm/features.py, each feature's definition) -> the unit the document shows.
FEATURE_UNITS: dict[str, tuple[str, str]] = {
    "f_SVfb": ("m/A", "mm/A"), "f_SVtm": ("A/m", "mA/mm"), "f_SVjpd": ("1", "1"), "f_SVjpo": ("1", "1"),
    "f_LVDT": ("1", "1"), "f_HALeak": ("m/Pa", "um/bar"), "f_HAsb": ("Pa*s^2/m^2", "bar*s^2/mm^2"),
}


def feature_label(feature: str) -> str:
    """A feature's name with the unit it is shown in: "f_HALeak (µm/bar)"; a dimensionless one as named."""
    unit = FEATURE_UNITS.get(feature, ("1", "1"))[1]
    return feature if unit == "1" else f"{feature} ({unit_label(unit)})"


def feature_value(value: Any, feature: str) -> float | None:
    """A feature value (SI, as phm writes it) in the unit `feature_label` names."""
    si, unit = FEATURE_UNITS.get(feature, ("1", "1"))
    return in_unit(value, si, unit)
