"""Numbers for people: SI values shown in engineering units, with a fixed number of significant digits.

Result folders hold SI values; the document shows bar, mm, L/min, mA and degC where the channel vocabulary
(`bench_data.channels`) does, and SI elsewhere. Formatting is deterministic (no locale), and a value that is
not there is shown as "—".
"""

from __future__ import annotations

import math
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
