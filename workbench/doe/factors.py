"""Factors of a design of experiments: what a sweep varies, with its unit, levels or range, and its bounds.

A factor is one of

- a model **parameter** (any name of `workbench.model.parameters`, e.g. `oil_viscosity_40C` in `cSt`);
- a **fault** severity (`magnet`, `feedback_spring`, ... or `fault_magnet`; the parameter table's bounds apply);
- an **operating condition**: `supply` (a fraction of the nominal 345 bar supply in `%`, or an absolute
  pressure), `load` (a fraction of the stall force in `%`, or a force), `temperature` (oil, e.g. `degC`),
  `leakage` (internal leakage of EHSA A's piston seal in the one leakage vocabulary of
  `workbench.model.leakage`: a flow at 270 bar and 40 degC such as `L/min`, or at a stated pressure
  (`unit = "L/min @ 200 bar"`), set through the seal gap of Eq. 5 with each point's parameters; a flow below
  what the table's tightest gap, 1 um, passes takes that gap; or the seal gap itself as a length). Its levels,
  `low` and `high` may also be text ("3.03 L/min", "3 L/min @ 200 bar", "23.4 um"): read by
  `workbench.model.leakage.read_leakage` and held in the factor's unit (from the first text when `unit` is
  empty); one factor holds either gaps or flows, at one reference pressure. A leakage parameter (`h_leak`)
  takes text seal gaps the same way;
- a **scenario setting**: `scenario` (a built-in scenario name, text levels) or `duration` (s).

Levels are written in the factor's `unit` (parsed by `bench_data.units`) and held in SI inside (`Factor.to_si`).
Every level a design produces is checked against the factor's bounds before anything runs (`check_value`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from bench_data.errors import BadInputError

#: Nominal supply pressure (Pa, gauge): the 5000 psi class of the seed (section 2; DESIGN.md).
NOMINAL_SUPPLY = 345.0e5
#: Supply range accepted as a fraction of nominal (the bench runs 85-100 %, seed section 3.2; the virtual
#: bench accepts 50-110 %).
SUPPLY_RANGE = (0.5, 1.1)
#: Load range as a fraction of stall: at or beyond stall no equilibrium exists (workbench.linear.trim).
LOAD_RANGE = (-0.95, 0.95)
#: Oil temperature range (K): -40 to 150 degC, the MIL-PRF-83282 fluid's usable span (plausible estimate).
TEMPERATURE_RANGE = (233.15, 423.15)
#: Internal leakage at 270 bar accepted (m^3/s): 0 to 20 L/min (the seed's detection average is 3.03 L/min).
LEAKAGE_RANGE = (0.0, 20.0e-3 / 60.0)
#: Scenario duration range (s).
DURATION_RANGE = (0.1, 600.0)

CONDITIONS = ("supply", "load", "temperature", "leakage")
SCENARIO_SETTINGS = ("scenario", "duration")
KINDS = ("parameter", "fault", "condition", "scenario")

# condition -> {quantity of bench_data.units: (what it means, SI bounds)}
_CONDITION_QUANTITIES: dict[str, dict[str, tuple[str, tuple[float, float]]]] = {
    "supply": {"dimensionless": ("fraction", SUPPLY_RANGE),
               "pressure": ("pressure", (SUPPLY_RANGE[0] * NOMINAL_SUPPLY, SUPPLY_RANGE[1] * NOMINAL_SUPPLY))},
    "load": {"dimensionless": ("fraction", LOAD_RANGE), "force": ("force", (-math.inf, math.inf))},
    "temperature": {"temperature": ("temperature", TEMPERATURE_RANGE)},
    "leakage": {"volume flow": ("flow", LEAKAGE_RANGE), "length": ("gap", (-math.inf, math.inf))},
}


_QUANTITY_WORDS = {"dimensionless": "a fraction (%)", "pressure": "a pressure", "force": "a force",
                   "temperature": "a temperature", "volume flow": "a flow", "length": "a seal gap (length)"}


@dataclass(frozen=True)
class Factor:
    """One factor: `name` (its column), `kind`, `target` (parameter name or condition/setting), `unit`.

    `levels` (in `unit`, numbers or for `scenario` text) serve factorial designs and explicit points; `low` and
    `high` (in `unit`) span the continuous designs (coded -1 and +1, or 0 and 1 for space-filling designs).
    `meaning` tells how the worker applies it ("fraction", "pressure", "flow", "gap", ...; see `resolve`).
    """

    name: str
    kind: str
    target: str
    unit: str
    si_unit: str
    factor: float  # SI = factor * value + offset
    offset: float
    lower: float  # SI bounds
    upper: float
    meaning: str
    levels: tuple[Any, ...] = ()
    low: float | None = None
    high: float | None = None
    reference_pressure: float | None = None  # Pa: a leakage flow factor's stated pressure (None: 270 bar)

    @property
    def categorical(self) -> bool:
        return self.kind == "scenario" and self.target == "scenario"

    def to_si(self, value: Any) -> Any:
        """A level in `unit` as its SI value (text levels unchanged)."""
        if self.categorical:
            return str(value)
        return self.factor * float(value) + self.offset

    def from_si(self, value: float) -> float:
        return (float(value) - self.offset) / self.factor

    def check_value(self, value: Any, where: str) -> None:
        """BadInputError naming `where` if a level (in `unit`) is outside the factor's bounds."""
        if self.categorical:
            from workbench.doe.responses import scenario_names

            if str(value) not in scenario_names():
                raise BadInputError(where, f"unknown scenario {value!r} (use {', '.join(scenario_names())})")
            return
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise BadInputError(where, f"level {value!r} is not a finite number")
        si = self.to_si(value)
        if not self.lower <= si <= self.upper:
            lo, hi = self.from_si(self.lower), self.from_si(self.upper)
            unit = "" if self.unit in ("", "dimensionless", "1") else f" {self.unit}"
            raise BadInputError(where, f"level {value:g}{unit} is outside the bounds of {self.target} "
                                       f"[{lo:.6g}, {hi:.6g}]{unit}")

    def describe(self) -> dict[str, Any]:
        described = {"name": self.name, "kind": self.kind, "target": self.target, "unit": self.unit,
                     "si_unit": self.si_unit, "meaning": self.meaning, "levels": list(self.levels),
                     "low": self.low, "high": self.high}
        if self.reference_pressure is not None:
            described["reference_pressure_bar"] = self.reference_pressure / 1e5
        return described

    def leakage_note(self) -> str | None:
        """The one echo line of a leakage flow factor: its levels (or range) and the seal gaps they give the
        nominal unit at 40 degC (each point converts with its own parameters); None for any other factor."""
        if not (self.target == "leakage" and self.meaning == "flow"):
            return None
        from workbench.model.leakage import leakage_level
        from workbench.model.parameters import ParameterSet

        values = list(self.levels) or [v for v in (self.low, self.high) if v is not None]
        nominal = ParameterSet.nominal()
        levels = [leakage_level("flow", self.to_si(v), nominal, reference_pressure=self.reference_pressure,
                                where=f"factor {self.name}") for v in values]
        if not levels:
            return None
        dp = levels[0].reference_pressure / 1e5
        shown = ", ".join(f"{v:g}" for v in values)
        gaps = ", ".join(f"{max(lv.gap, nominal.spec('h_leak').lower) * 1e6:.3g}" for lv in levels)
        return (f"factor {self.name}: leakage {shown} {self.unit} at {dp:.4g} bar = seal gap {gaps} um of the "
                "nominal unit at 40 °C (each point converts with its own parameters)")


def _conversion(unit: str, where: str):
    from bench_data.units import conversion

    try:
        return conversion(unit)
    except BadInputError:
        raise BadInputError(where, f"unit {unit!r} is not a known unit") from None


def _kind_of(target: str) -> str:
    from workbench.model.parameters import FAULT_NAMES, ParameterSet

    if target in CONDITIONS:
        return "condition"
    if target in SCENARIO_SETTINGS:
        return "scenario"
    if target in FAULT_NAMES or f"fault_{target}" in FAULT_NAMES:
        return "fault"
    if target in ParameterSet.nominal():
        return "parameter"
    raise BadInputError(target, "unknown factor (not a model parameter, fault, operating condition "
                                f"({', '.join(CONDITIONS)}) or scenario setting ({', '.join(SCENARIO_SETTINGS)}))")


def _is_leakage_parameter(name: str) -> bool:
    return name == "h_leak" or name.endswith("_h_leak")


def _leakage_levels(target: str, unit: str, levels: Sequence[Any], low: Any, high: Any, where: str):
    """A leakage factor's unit, levels, low and high with every text read by `read_leakage` and expressed in the
    factor's unit (the first text's, "um" or "L/min", when `unit` is empty), and its stated reference pressure
    (Pa, None for the default 270 bar). One factor holds gaps or flows, at one reference pressure."""
    from bench_data.units import LEAK_REFERENCE_DELTA_P
    from workbench.model.leakage import read_leakage

    unit_text, at, _ = str(unit).partition("@")
    stated, kind_u = None, None
    if at:
        kind_u, _, stated = read_leakage(f"1 {unit}", where)[:3]
    elif unit_text.strip():
        quantity = _conversion(unit_text.strip(), where).quantity
        kind_u = {"length": "gap", "volume flow": "flow"}.get(quantity)
    texts = [(f"{where}.levels[{i}]", v) for i, v in enumerate(levels) if isinstance(v, str)]
    texts += [(f"{where}.{k}", v) for k, v in (("low", low), ("high", high)) if isinstance(v, str)]
    read = {}
    for loc, text in texts:
        kind, si, dp = read_leakage(text, loc)[:3]
        if kind_u is None:
            kind_u, stated, unit_text = kind, dp, ("um" if kind == "gap" else "L/min")
        if kind != kind_u:
            spelled = "seal gaps" if kind_u == "gap" else "flows"
            raise BadInputError(loc, f"{text!r} is a {'seal gap' if kind == 'gap' else 'flow'}; the factor's "
                                     f"levels are {spelled} (one factor holds gaps or flows)")
        if (dp or LEAK_REFERENCE_DELTA_P) != (stated or LEAK_REFERENCE_DELTA_P):
            raise BadInputError(loc, f"{text!r} is quoted at another pressure than the factor's "
                                     f"{(stated or LEAK_REFERENCE_DELTA_P) / 1e5:.4g} bar (one reference "
                                     "pressure per factor)")
        read[loc] = si
    if kind_u == "flow" and target != "leakage":
        raise BadInputError(where, f"{target} is a seal gap; give a leakage flow as the 'leakage' factor")
    if not texts:
        return unit_text.strip(), levels, low, high, stated
    conv = _conversion(unit_text.strip(), where)
    as_unit = lambda loc, v: float(conv.from_si(read[loc])) if loc in read else v  # noqa: E731
    levels = [as_unit(f"{where}.levels[{i}]", v) for i, v in enumerate(levels)]
    return (unit_text.strip(), levels, as_unit(f"{where}.low", low), as_unit(f"{where}.high", high), stated)


def make_factor(
    name: str,
    *,
    unit: str = "",
    levels: Sequence[Any] = (),
    low: float | str | None = None,
    high: float | str | None = None,
    target: str | None = None,
    kind: str | None = None,
    where: str | None = None,
) -> Factor:
    """A checked `Factor` (see the module docstring); every level and low/high is checked against its bounds.

    Parameters
    ----------
    name : str
        Column name of the factor; also its target when `target` is None.
    unit : str
        Unit of the levels ("%", "bar", "L/min", "degC", "um", "cSt", ...); "" for SI / dimensionless.
    levels : sequence
        Levels in `unit` (factorial designs, explicit points); a leakage factor's may be text with its unit
        ("3.03 L/min @ 270 bar", "23.4 um").
    low, high : float or str, optional
        Range in `unit` (continuous designs); text for a leakage factor, as `levels`.
    target : str, optional
        The parameter, fault, condition or scenario setting it sets (default `name`).
    kind : str, optional
        "parameter", "fault", "condition" or "scenario" (inferred from `target` when None).
    where : str, optional
        What error messages name (default `factor NAME`).
    """
    from workbench.model.parameters import ParameterSet

    where = where or f"factor {name}"
    target = target or name
    try:
        inferred = _kind_of(target)
    except BadInputError as err:
        raise BadInputError(where, f"{target!r} is an {err.what}") from None
    if kind is not None and kind != inferred:
        if kind not in KINDS:
            raise BadInputError(where, f"unknown kind {kind!r} (use {', '.join(KINDS)})")
        raise BadInputError(where, f"{target!r} is a {inferred}, not a {kind}")
    kind = inferred
    reference_pressure = None
    if target == "leakage" or (kind == "parameter" and _is_leakage_parameter(target)):
        unit, levels, low, high, reference_pressure = _leakage_levels(target, unit, levels, low, high, where)
    if kind == "scenario" and target == "scenario":
        f = Factor(name, kind, target, "", "", 1.0, 0.0, -math.inf, math.inf, "scenario", tuple(levels))
        if low is not None or high is not None:
            raise BadInputError(where, "a scenario factor takes text levels, not low/high")
    else:
        conv = _conversion(unit, where)
        if kind in ("parameter", "fault"):
            from workbench.model.parameters import fault_parameter

            pname = fault_parameter(target, ParameterSet.nominal()) if kind == "fault" else target
            spec = ParameterSet.nominal().spec(pname)
            try:
                from workbench.model.parameters import convert

                factor = convert(1.0, unit or spec.unit, spec.unit) - convert(0.0, unit or spec.unit, spec.unit)
                offset = convert(0.0, unit or spec.unit, spec.unit)
            except Exception:  # noqa: BLE001 - pint raises several error types for a dimension clash
                raise BadInputError(where, f"unit {unit!r} is not a unit of {pname} ({spec.unit})") from None
            f = Factor(name, kind, pname, unit or spec.unit, spec.unit, factor, offset, spec.lower, spec.upper,
                       "parameter", tuple(levels), low, high)
        elif kind == "condition":
            options = _CONDITION_QUANTITIES[target]
            if conv.quantity not in options:
                allowed = " or ".join(_QUANTITY_WORDS[q] for q in options)
                raise BadInputError(where, f"unit {unit!r} is a {conv.quantity}; {target} takes {allowed}")
            meaning, (lo, hi) = options[conv.quantity]
            if target == "leakage" and meaning == "gap":
                spec = ParameterSet.nominal().spec("h_leak")
                lo, hi = spec.lower, spec.upper
            f = Factor(name, kind, target, unit, conv.si_unit, conv.factor, conv.offset, lo, hi, meaning,
                       tuple(levels), low, high, reference_pressure if meaning == "flow" else None)
        else:  # duration
            if conv.quantity != "time":
                raise BadInputError(where, f"unit {unit!r} is a {conv.quantity}; duration takes a time")
            f = Factor(name, kind, target, unit, "s", conv.factor, conv.offset, *DURATION_RANGE, "duration",
                       tuple(levels), low, high)
    for i, v in enumerate(f.levels):
        f.check_value(v, f"{where}.levels[{i}]")
    if len(set(map(str, f.levels))) != len(f.levels):
        raise BadInputError(f"{where}.levels", "a level is given twice")
    for label, v in (("low", f.low), ("high", f.high)):
        if v is not None:
            f.check_value(v, f"{where}.{label}")
    if f.low is not None and f.high is not None and not f.low < f.high:
        raise BadInputError(where, f"low ({f.low:g}) must be below high ({f.high:g})")
    return f


def check_factors(factors: Sequence[Factor]) -> None:
    """Names unique, one factor per target."""
    names = [f.name for f in factors]
    if not factors:
        raise BadInputError("factors", "give at least one factor")
    for n in names:
        if names.count(n) > 1:
            raise BadInputError(f"factor {n}", "the same factor name is given twice")
    targets = [f.target for f in factors]
    for f in factors:
        if targets.count(f.target) > 1:
            raise BadInputError(f"factor {f.name}", f"{f.target} is set by two factors")
