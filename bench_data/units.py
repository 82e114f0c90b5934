"""Units at the edges: parse a rig's unit string and convert values to SI (and back for display).

`to_si(values, "bar")` returns `(values in Pa, "Pa")`. pint parses the unit once (imported lazily, it costs a few
tenths of a second); the conversion itself is a cached affine map `si = factor * value + offset`, so repeated
calls are plain NumPy. SI spellings are those of `bench_data.channels` ("Pa", "m", "m^3/s", "A", "K", "N", ...).
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench_data.errors import BadInputError

#: Named constants of the unit layer: one of each in the workbench.
BAR = 1.0e5  # Pa per bar
LPM = 1.0e-3 / 60.0  # m^3/s per L/min
MM = 1.0e-3  # m per mm
#: The pressure drop at which leakage flows are quoted (seed, section 5: detection "at an average 3.03 L/min
#: under a 270 bar pressure drop"); every table of leakage in L/min names it.
LEAK_REFERENCE_DELTA_P = 270.0 * BAR  # Pa

# Spellings seen on rigs that pint does not know, or knows differently.
_ALIASES = {
    "°c": "degC", "ºc": "degC", "deg c": "degC", "degc": "degC", "celsius": "degC",
    "°f": "degF", "degf": "degF",
    "lpm": "L/min", "l/min": "L/min", "l/s": "L/s", "l/h": "L/h",
    "bara": "bar", "psia": "psi", "mbar": "millibar",
    "sec": "s", "secs": "s", "-": "", "1": "",
}

# The SI spellings used by the channel vocabulary, with a plain name of the quantity; a unit is matched to the
# first entry of the same dimensionality.
_SI_UNITS = (
    ("s", "time"), ("m", "length"), ("Pa", "pressure"), ("A", "current"), ("K", "temperature"),
    ("m^3/s", "volume flow"), ("N", "force"), ("V", "voltage"), ("m/s", "velocity"), ("Hz", "frequency"),
    ("m^3", "volume"), ("W", "power"), ("kg", "mass"), ("1", "dimensionless"),
)

_PINT_SPELLING = {"m^3/s": "m**3/s", "m^3": "m**3", "1": "dimensionless"}


@dataclass(frozen=True)
class UnitConversion:
    """An affine map from a unit to its SI unit: `si = factor * value + offset`."""

    unit: str  # as written in the file
    si_unit: str
    quantity: str  # "pressure", "length", ...
    factor: float
    offset: float

    def to_si(self, values: Any) -> np.ndarray:
        arr = np.asarray(values, dtype=np.float64)
        if self.factor == 1.0 and self.offset == 0.0:
            return arr.copy()
        return arr * self.factor + self.offset if self.offset else arr * self.factor

    def from_si(self, values: Any) -> np.ndarray:
        arr = np.asarray(values, dtype=np.float64)
        if self.factor == 1.0 and self.offset == 0.0:
            return arr.copy()
        return (arr - self.offset) / self.factor


@functools.lru_cache(maxsize=1)
def registry():
    """The shared pint registry (created on first use)."""
    import pint

    reg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    return reg


def normalise_unit(unit: str) -> str:
    """The unit string as pint should read it (strips, applies the rig aliases)."""
    text = str(unit).strip()
    return _ALIASES.get(text.lower(), text)


@functools.lru_cache(maxsize=512)
def conversion(unit: str) -> UnitConversion:
    """The conversion of `unit` to SI. Raises `BadInputError("unit '...'", ...)` for an unknown unit."""
    import pint

    text = normalise_unit(unit)
    reg = registry()
    try:
        parsed = reg.Unit(text) if text else reg.dimensionless
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError, AttributeError, TypeError,
            ValueError, AssertionError, SyntaxError) as err:
        raise BadInputError(f"unit {unit!r}", "not a known unit") from err
    for si_unit, quantity in _SI_UNITS:  # noqa: B007 (both kept after the loop)
        target = reg.Unit(_PINT_SPELLING.get(si_unit, si_unit))
        if target.dimensionality == parsed.dimensionality:
            break
    else:
        target = reg.Quantity(1.0, parsed).to_base_units().units
        si_unit, quantity = f"{target:~C}", str(parsed.dimensionality)
    offset = float(reg.Quantity(0.0, parsed).to(target).magnitude)
    # The factor from a difference of two quantities (a delta unit), so offset units (degC) stay exact.
    factor = float((reg.Quantity(1.0, parsed) - reg.Quantity(0.0, parsed)).to(target).magnitude)
    return UnitConversion(str(unit), si_unit, quantity, factor, offset)


def to_si(values: Any, unit: str) -> tuple[np.ndarray, str]:
    """Values in `unit` converted to SI: `(array, si_unit)`; `to_si([1, 2], "bar")` gives `([1e5, 2e5], "Pa")`."""
    conv = conversion(unit)
    return conv.to_si(values), conv.si_unit


def from_si(values: Any, unit: str) -> np.ndarray:
    """SI values expressed in `unit` (for display and engineering-unit files)."""
    return conversion(unit).from_si(values)


def quantity_name(si_unit: str) -> str:
    """Plain name of the quantity measured in `si_unit` ("Pa" -> "pressure")."""
    for spelling, name in _SI_UNITS:
        if spelling == si_unit:
            return name
    return si_unit


_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")
_PINT_ERRORS = ("UndefinedUnitError", "DefinitionSyntaxError")


def _pint_spelling(unit: str) -> str:
    text = normalise_unit(unit)
    return _PINT_SPELLING.get(text, text.replace("^", "**")) if text not in ("", "1") else "dimensionless"


@functools.cache
def _affine(src: str, dst: str) -> tuple[float, float]:
    """(factor, offset) with dst_value = factor * src_value + offset; pint's errors on an unknown unit or a
    dimension clash."""
    q = registry().Quantity
    y0 = q(0.0, _pint_spelling(src)).to(_pint_spelling(dst)).magnitude
    y1 = q(1.0, _pint_spelling(src)).to(_pint_spelling(dst)).magnitude
    return float(y1 - y0), float(y0)


def convert(value: float, src: str, dst: str) -> float:
    """A value converted between two units ('^' allowed), offset units such as degC included."""
    factor, offset = _affine(src, dst)
    return factor * float(value) + offset


def convert_difference(value: float, src: str, dst: str) -> float:
    """A difference (a tolerance, a span) converted between two units: no offset."""
    return _affine(src, dst)[0] * float(value)


def typed_unit(text: Any) -> str:
    """The unit a quantity was written in ("3000 psi" -> "psi", "0.8 gal/min" -> "gal/min"); "" for a bare
    number or anything `parse_quantity` would not read as a number with a unit. For echoing a value back in the
    user's unit."""
    if isinstance(text, bool | int | float):
        return ""
    match = _NUMBER_UNIT.match(str(text).strip())
    return match.group(2) if match else ""


def parse_quantity(text: Any, si_unit: str, where: str) -> float:
    """A scalar written with its unit ("345 bar", "0.3mm", "40 degC") in `si_unit`; a bare number is taken as
    SI. Every problem is one `BadInputError` naming `where`: the workbench's one parser of quantities."""
    import pint

    if isinstance(text, bool):
        raise BadInputError(where, f"expected a number with a unit, got {text!r}")
    if isinstance(text, int | float):
        return float(text)
    raw = str(text).strip()
    try:
        return float(raw)  # a bare number, "inf" and "nan" included (as to_dict writes them)
    except ValueError:
        pass
    match = _NUMBER_UNIT.match(raw)
    if not match:
        raise BadInputError(where, f"{raw!r} is not a number with a unit")
    number, unit = match.groups()
    if not unit:
        return float(number)
    try:
        return convert(float(number), unit, si_unit)
    except pint.errors.DimensionalityError:
        try:
            quantity = conversion(unit).quantity
        except BadInputError:
            quantity = "other quantity"
        expected = f"{quantity_name(si_unit)} ({si_unit})"
        raise BadInputError(where, f"{raw!r} is a {quantity}, expected a {expected}") from None
    except Exception:  # pint raises several error types for an unknown or malformed unit
        raise BadInputError(where, f"{raw!r}: unit {unit!r} is not a known unit") from None
