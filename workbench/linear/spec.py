"""Operating points in engineering units: parsing `--at` and `--sweep` strings into SI values.

`"ps=345 bar, load=30 %, x=0 mm, leak=0 L/min, T=40 degC"` becomes an `OperatingPoint` (SI inside);
`"leak=0:6 L/min:13"` becomes a `SweepSpec` of 13 evenly spaced leakage values. Anything malformed raises
`BadInputError` naming the key, so the CLI can print one line and exit 2 before it writes anything.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from bench_data.errors import BadInputError
from bench_data.units import BAR, LPM

ZERO_CELSIUS = 273.15  # K

# unit spelling -> (quantity, factor to SI, offset to SI)
_UNITS: dict[str, tuple[str, float, float]] = {
    "Pa": ("pressure", 1.0, 0.0),
    "kPa": ("pressure", 1.0e3, 0.0),
    "MPa": ("pressure", 1.0e6, 0.0),
    "bar": ("pressure", BAR, 0.0),
    "psi": ("pressure", 6894.757293168, 0.0),  # NIST SP 811
    "m": ("length", 1.0, 0.0),
    "mm": ("length", 1.0e-3, 0.0),
    "um": ("length", 1.0e-6, 0.0),
    "µm": ("length", 1.0e-6, 0.0),
    "L/min": ("flow", LPM, 0.0),
    "lpm": ("flow", LPM, 0.0),
    "m^3/s": ("flow", 1.0, 0.0),
    "N": ("force", 1.0, 0.0),
    "kN": ("force", 1.0e3, 0.0),
    "%": ("fraction", 0.01, 0.0),
    "K": ("temperature", 1.0, 0.0),
    "degC": ("temperature", 1.0, ZERO_CELSIUS),
    "°C": ("temperature", 1.0, ZERO_CELSIUS),
    "": ("number", 1.0, 0.0),
}
_UNITS_LOWER = {k.lower(): v for k, v in _UNITS.items()}

# key -> (attribute of OperatingPoint, accepted quantities); aliases share an attribute.
_KEYS: dict[str, tuple[str, tuple[str, ...]]] = {
    "ps": ("supply_pressure", ("pressure",)),
    "p_s": ("supply_pressure", ("pressure",)),
    "pr": ("return_pressure", ("pressure",)),
    "p_r": ("return_pressure", ("pressure",)),
    "load": ("load", ("fraction", "force")),
    "x": ("rod_position", ("length",)),
    "leak": ("leak", ("flow", "length")),
    "t": ("oil_temperature", ("temperature",)),
}

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_VALUE = re.compile(rf"^\s*({_NUMBER})\s*(\S*)\s*$")


@dataclass(frozen=True)
class OperatingPoint:
    """Where to trim the actuator, in SI. `None` leaves the model's nominal value (or a neutral default).

    `load_fraction` is a fraction of the stall force (1.0 = stall), `load_force` an absolute force in N (positive
    resists extension); at most one is set. `leak_flow` is the internal leakage flow at 270 bar (m^3/s) and
    `seal_gap` the leak-path gap height h_leak (m); at most one is set. `faults` maps fault-parameter names to
    severities (0 = healthy).
    """

    supply_pressure: float = 345.0 * BAR  # 5000 psi class, seed section 2 / DESIGN.md
    return_pressure: float | None = None
    load_fraction: float | None = None
    load_force: float | None = None
    rod_position: float = 0.0
    leak_flow: float | None = None
    seal_gap: float | None = None
    oil_temperature: float = 40.0 + ZERO_CELSIUS
    faults: Mapping[str, float] = field(default_factory=dict)

    def replace(self, **changes) -> OperatingPoint:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class SweepSpec:
    """One swept key: `values` in SI (as `OperatingPoint.with_value` expects) and `display` in the given unit."""

    key: str  # as the user wrote it (ps, load, x, leak, T or a fault name)
    attr: str  # what it sets (see `with_value`)
    quantity: str  # pressure, fraction, force, ...
    values: tuple[float, ...]
    display: tuple[float, ...]
    unit: str

    def points(self, base: OperatingPoint) -> list[OperatingPoint]:
        return [with_value(base, self.attr, v, self.quantity) for v in self.values]


def _parse_value(key: str, text: str, allowed: tuple[str, ...]) -> tuple[float, str, str]:
    """(SI value, quantity, unit spelling) of `text` such as `345 bar`; the key names any error."""
    match = _VALUE.match(text)
    if not match:
        raise BadInputError(key, f"cannot read {text.strip()!r} as a number with a unit")
    number, unit = float(match.group(1)), match.group(2)
    if not math.isfinite(number):
        raise BadInputError(key, f"value {text.strip()!r} is not finite")
    spec = _UNITS_LOWER.get(unit.lower())
    if spec is None or spec[0] not in allowed:
        units = ", ".join(u for u, s in _UNITS.items() if s[0] in allowed and u) or "no unit"
        raise BadInputError(key, f"unit {unit or '(none)'!r} is not accepted here (use {units})")
    quantity, factor, offset = spec
    return number * factor + offset, quantity, unit


def _key_spec(key: str, fault_names: tuple[str, ...]) -> tuple[str, tuple[str, ...]]:
    norm = key.strip().lower()
    if norm in _KEYS:
        return _KEYS[norm]
    if key.strip() in fault_names:
        return f"fault:{key.strip()}", ("number", "fraction", "length")
    known = ", ".join([*(k if k != "t" else "T" for k in _KEYS), *fault_names])
    raise BadInputError(key.strip() or "(empty key)", f"unknown operating-point key (known: {known})")


def with_value(op: OperatingPoint, attr: str, value: float, quantity: str) -> OperatingPoint:
    """`op` with one attribute set to an SI `value` of `quantity` (which tells load % from N, flow from gap).

    `attr` is an `OperatingPoint` field, "load", "leak" or "fault:NAME".
    """
    if attr.startswith("fault:"):
        return op.replace(faults={**op.faults, attr[6:]: value})
    if attr == "load":
        if quantity == "fraction":
            return op.replace(load_fraction=value, load_force=None)
        return op.replace(load_force=value, load_fraction=None)
    if attr == "leak":
        if quantity == "flow":
            return op.replace(leak_flow=value, seal_gap=None)
        return op.replace(seal_gap=value, leak_flow=None)
    return op.replace(**{attr: value})


def _check_range(key: str, attr: str, value: float, quantity: str) -> None:
    """What can be refused without the model (stall in N and fault bounds are checked by the trim)."""
    if attr in ("supply_pressure", "return_pressure", "oil_temperature") and value <= 0.0:
        raise BadInputError(key, f"must be positive (got {value:g} in SI)")
    if attr == "leak" and value < 0.0:
        raise BadInputError(key, "leakage cannot be negative")
    if attr == "load" and quantity == "fraction" and not -1.0 < value < 1.0:
        raise BadInputError(key, f"{100 * value:g} % is at or beyond stall: no equilibrium exists")


def parse_at(text: str, fault_names: tuple[str, ...] = (), base: OperatingPoint | None = None) -> OperatingPoint:
    """Parse `"ps=345 bar, load=30 %, x=0 mm, leak=0 L/min, T=40 degC"` (keys in any order, all optional)."""
    op = base or OperatingPoint()
    seen: set[str] = set()
    for item in filter(None, (s.strip() for s in text.split(","))):
        if "=" not in item:
            raise BadInputError(item, "expected KEY=VALUE UNIT")
        key, value = (s.strip() for s in item.split("=", 1))
        attr, allowed = _key_spec(key, fault_names)
        if attr in seen:
            raise BadInputError(key, "given twice")
        seen.add(attr)
        si, quantity, _ = _parse_value(key, value, allowed)
        _check_range(key, attr, si, quantity)
        op = with_value(op, attr, si, quantity)
    return op


def given_units(text: str, fault_names: tuple[str, ...] = ()) -> dict[str, str]:
    """The unit each key of an `--at` text was typed in, by `OperatingPoint` attribute ("supply_pressure",
    "load", "leak", ...): `"ps=3000 psi, x=0 mm"` -> {"supply_pressure": "psi", "rod_position": "mm"}. Keys
    without a unit and items `parse_at` would refuse are left out (it reports them)."""
    units: dict[str, str] = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, sep, value = item.partition("=")
        match = _VALUE.match(value.partition("@")[0])
        try:
            attr = _key_spec(key, fault_names)[0]
        except BadInputError:
            continue
        unit = match.group(2) if match else value.strip().partition(" ")[2].partition("@")[0].strip()
        if sep and unit:
            units[attr] = unit
    return units


def parse_sweep(text: str, fault_names: tuple[str, ...] = ()) -> SweepSpec:
    """Parse `"leak=0:6 L/min:13"`: KEY=START:STOP UNIT:COUNT (COUNT >= 2, evenly spaced, both ends included)."""
    if "=" not in text:
        raise BadInputError(text.strip() or "sweep", "expected KEY=START:STOP UNIT:COUNT")
    key, rest = (s.strip() for s in text.split("=", 1))
    attr, allowed = _key_spec(key, fault_names)
    parts = rest.split(":")
    if len(parts) != 3:
        raise BadInputError(key, f"expected START:STOP UNIT:COUNT, got {rest!r}")
    start_text, stop_text, count_text = parts
    stop_match = _VALUE.match(stop_text)
    if not stop_match:
        raise BadInputError(key, f"cannot read {stop_text.strip()!r} as a number with a unit")
    unit = stop_match.group(2)
    start_match = _VALUE.match(start_text)
    start_unit = "" if start_match is None or start_match.group(2) else f" {unit}"
    start, _, _ = _parse_value(key, start_text.strip() + start_unit, allowed)
    stop, quantity, _ = _parse_value(key, stop_text, allowed)
    try:
        count = int(count_text.strip())
    except ValueError:
        raise BadInputError(key, f"sweep count {count_text.strip()!r} is not an integer") from None
    if count < 2 or count > 1000:
        raise BadInputError(key, f"sweep count must be between 2 and 1000 (got {count})")
    for v in (start, stop):
        _check_range(key, attr, v, quantity)
    values = np.linspace(start, stop, count)
    _, factor, offset = _UNITS_LOWER[unit.lower()]
    display = (values - offset) / factor
    return SweepSpec(
        key.strip(), attr, quantity, tuple(float(v) for v in values), tuple(float(v) for v in display), unit
    )
