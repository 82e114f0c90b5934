"""Requirements: read from TOML, evaluated against result summaries as PASS, FAIL or OPEN.

A requirement names its value by one or more paths into result summaries (`reports.paths`), an aggregate over
the values found, a comparison and a limit. A requirement whose value is not present in the folders given is
OPEN: not shown, so not passed. A requirement whose value carries an expanded uncertainty U (`uncertainty`
names one ± field) and passes by a margin smaller than U is FLAGGED: not demonstrated, so not passed either.
The file format is in `reports/SCHEMAS.md`; the default set is
`reports/requirements_default.toml`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from bench_data.checksums import sha256_file
from bench_data.errors import BadInputError
from bench_data.tomlfile import error_location, read_toml
from reports.folders import Folder
from reports.model import MISSING, RequirementResult, Verdict
from reports.paths import MISSING_VALUE, Hit, SummaryPath, parse_path
from reports.paths import resolve as resolve_path
from reports.units import ENGINEERING, as_number, fmt

DEFAULT_REQUIREMENTS = Path(__file__).with_name("requirements_default.toml")

Compare = Literal[">=", ">", "<=", "<", "==", "within", "inside", "agrees"]

#: An estimate within this relative distance of a bound is at the bound (the fit summary's `at_bound` rule).
AT_BOUND_RTOL = 1e-6


class RequirementSpec(BaseModel):
    """One `[[requirement]]` table of the TOML file."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    id: str = Field(min_length=1)
    text: str = Field(min_length=1)
    source: str | list[str]
    compare: Compare
    aggregate: Literal["min", "max", "all"] = "all"
    limit: float | bool | str | list[float] | None = None
    band: list[str] | None = None
    interval: list[str] | None = None
    reference: str | None = None
    uncertainty: list[str] | None = None
    unit: str = ""
    only_if_given: bool = False  # applies only when a folder of its kind is given (else left out, not OPEN)

    @field_validator("source")
    @classmethod
    def _non_empty(cls, value: str | list[str]) -> str | list[str]:
        if not value:
            raise ValueError("must name at least one path")
        return value

    @model_validator(mode="after")
    def _consistent(self) -> RequirementSpec:
        if self.interval is not None:
            if len(self.interval) != 2 or self.band is None or len(self.band) != 2:
                raise ValueError("interval = [low_field, high_field] needs band = [low_field, high_field] (the "
                                 "value is the interval's width in per cent of the band's)")
            if self.compare not in (">=", ">", "<=", "<"):
                raise ValueError("interval takes compare '<=', '<', '>=' or '>'")
        if self.compare == "agrees":
            if not self.reference or not self.uncertainty:
                raise ValueError("'agrees' needs reference = field and uncertainty = [field(s) of ± U]")
            if self.limit is not None or self.band is not None:
                raise ValueError("'agrees' takes no limit or band (the limit is the combined uncertainty)")
            return self
        if self.compare == "inside":
            if self.band is None or len(self.band) != 2:
                raise ValueError("'inside' needs band = [low_field, high_field]")
            if self.aggregate != "all":
                raise ValueError("'inside' takes aggregate = \"all\"")
            return self
        if self.compare == "within":
            if self.band is None and not (isinstance(self.limit, list) and len(self.limit) == 2):
                raise ValueError("'within' needs limit = [low, high] or band = [low_field, high_field]")
            if self.band is not None and len(self.band) != 2:
                raise ValueError("band must name two fields [low_field, high_field]")
            if self.aggregate != "all":
                raise ValueError("'within' takes aggregate = \"all\"")
        elif self.compare == "==":
            if self.limit is None or isinstance(self.limit, list):
                raise ValueError("'==' needs a single limit")
            if self.aggregate != "all":
                raise ValueError("'==' takes aggregate = \"all\"")
        elif isinstance(self.limit, bool) or not isinstance(self.limit, int | float):
            raise ValueError(f"'{self.compare}' needs a numeric limit")
        numbers = self.limit if isinstance(self.limit, list) else [self.limit]
        if any(isinstance(v, float) and not math.isfinite(v) for v in numbers):
            raise ValueError(f"limit {self.limit!r} is not a finite number")
        if self.compare == "within" and isinstance(self.limit, list) and self.limit[0] > self.limit[1]:
            raise ValueError(f"limit [{self.limit[0]:g}, {self.limit[1]:g}] is not an interval [low, high] with "
                             "low <= high")
        if self.uncertainty is not None and len(self.uncertainty) not in (1, 2):
            raise ValueError("uncertainty names one field (±) or two fields (low, high)")
        return self

    @property
    def sources(self) -> list[str]:
        return [self.source] if isinstance(self.source, str) else list(self.source)


class DocumentInfo(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    id: str = "—"
    title: str = "Requirements"
    revision: str = "—"


class RequirementsFile(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    document: DocumentInfo = DocumentInfo()
    requirement: list[RequirementSpec] = Field(default_factory=list)


@dataclass(frozen=True)
class RequirementSet:
    path: Path
    sha256: str
    info: DocumentInfo
    specs: tuple[RequirementSpec, ...]
    paths: dict[str, tuple[SummaryPath, ...]]  # requirement id -> parsed sources


def _first_error(err: ValidationError, data: dict[str, Any]) -> str:
    """One line from pydantic's first error, naming the requirement by its id where possible."""
    first = err.errors()[0]
    loc = list(first["loc"])
    where = error_location(loc)
    if len(loc) >= 2 and loc[0] == "requirement" and isinstance(loc[1], int):
        try:
            ident = data["requirement"][loc[1]].get("id")
        except (KeyError, IndexError, AttributeError):
            ident = None
        rest = ".".join(str(p) for p in loc[2:])
        name = f"requirement '{ident}'" if ident else f"requirement #{loc[1] + 1}"
        where = f"{name}{(' key ' + repr(rest)) if rest else ''}"
    message = first["msg"].removeprefix("Value error, ")
    return f"{where}: {message}" if where else message


def load_requirements(path: str | Path = DEFAULT_REQUIREMENTS) -> RequirementSet:
    """Read and check a requirements TOML file (`BadInputError` naming the file and requirement if bad)."""
    path = Path(path)
    data = read_toml(path, what="requirements")
    try:
        parsed = RequirementsFile.model_validate(data)
    except ValidationError as err:
        raise BadInputError(path, _first_error(err, data)) from None
    if not parsed.requirement:
        raise BadInputError(path, "no [[requirement]] defined")
    seen: set[str] = set()
    paths: dict[str, tuple[SummaryPath, ...]] = {}
    for spec in parsed.requirement:
        if spec.id in seen:
            raise BadInputError(path, f"requirement id '{spec.id}' defined twice")
        seen.add(spec.id)
        paths[spec.id] = tuple(parse_path(s, f"{path}: requirement '{spec.id}'") for s in spec.sources)
    return RequirementSet(path, sha256_file(path), parsed.document, tuple(parsed.requirement), paths)


# ---------------------------------------------------------------------------------------------- evaluation


@dataclass(frozen=True)
class _Item:
    """One value of a requirement, checked: ok is None when the value (or its band) is not present."""

    label: str
    value: Any
    ok: bool | None
    margin: float | None
    low: float | None = None
    high: float | None = None
    hit: Hit | None = None
    u: float | None = None  # expanded uncertainty (±) of the value, when the requirement names one
    flagged: bool = False  # passes, but by less than its uncertainty


def _bounds(spec: RequirementSpec, hit: Hit) -> tuple[float | None, float | None]:
    if spec.band is None:
        low, high = spec.limit  # type: ignore[misc]
        return float(low), float(high)
    parent = hit.parent or {}
    return as_number(parent.get(spec.band[0])), as_number(parent.get(spec.band[1]))


def _sibling(hit: Hit, name: str) -> float | None:
    return as_number((hit.parent or {}).get(name))


def _u_of(spec: RequirementSpec, hit: Hit) -> float | None:
    """The ± expanded uncertainty named by `uncertainty` (one field; several are combined root-sum-square)."""
    if spec.uncertainty is None or (len(spec.uncertainty) != 1 and spec.compare != "agrees"):
        return None
    parts = [_sibling(hit, name) for name in spec.uncertainty]
    if any(p is None or not math.isfinite(p) for p in parts):
        return None
    return math.sqrt(sum(p * p for p in parts))  # type: ignore[operator]


def _check(spec: RequirementSpec, hit: Hit) -> _Item:
    item = _check_value(spec, hit)
    if spec.compare in (">=", ">", "<=", "<") and spec.interval is None and item.ok is not None:
        u = _u_of(spec, hit)
        if u is not None and item.margin is not None and math.isfinite(item.margin):
            return dataclasses.replace(item, u=u, flagged=bool(item.ok and item.margin < u))
    return item


def _check_value(spec: RequirementSpec, hit: Hit) -> _Item:
    if spec.compare == "agrees":
        value, reference, u = as_number(hit.value), _sibling(hit, spec.reference or ""), _u_of(spec, hit)
        if value is None or reference is None or u is None:
            return _Item(hit.label, value, None, None, hit=hit)
        diff = value - reference
        return _Item(hit.label, value, abs(diff) <= u, u - abs(diff), reference - u, reference + u, hit, u)
    if spec.interval is not None:
        lo, hi = (_sibling(hit, k) for k in spec.interval)
        band_lo, band_hi = (_sibling(hit, k) for k in spec.band or ())
        if None in (lo, hi, band_lo, band_hi) or not band_hi > band_lo:  # type: ignore[operator]
            return _Item(hit.label, None, None, None, hit=hit)
        value = 100.0 * (hi - lo) / (band_hi - band_lo)  # type: ignore[operator]
        hit = Hit(hit.label, value, hit.parent)
    if spec.compare == "inside":
        value = as_number(hit.value)
        low, high = _bounds(spec, hit)
        if value is None or low is None or high is None or not high > low:
            return _Item(hit.label, value, None, None, low, high, hit)
        # the distance to the nearer bound in per cent of the half range; within AT_BOUND_RTOL of a bound is at it
        half = (high - low) / 2
        margin = 100 * min(value - low, high - value) / half
        at_bound = any(abs(value - b) <= AT_BOUND_RTOL * max(abs(b), abs(half)) for b in (low, high))
        return _Item(hit.label, value, low < value < high and not at_bound, margin, low, high, hit)
    if spec.compare == "==":
        present = hit.value is not MISSING_VALUE and hit.value is not None
        return _Item(hit.label, hit.value, (hit.value == spec.limit) if present else None, None, hit=hit)
    value = as_number(hit.value)
    if value is None:
        return _Item(hit.label, None, None, None, hit=hit)
    if spec.compare == "within":
        low, high = _bounds(spec, hit)
        if low is None or high is None or not high > low:
            return _Item(hit.label, value, None, None, low, high, hit)
        half = (high - low) / 2
        margin = 100 * min(value - low, high - value) / half  # per cent of the half band
        return _Item(hit.label, value, low <= value <= high, margin, low, high, hit)
    limit = float(spec.limit)  # type: ignore[arg-type]
    margin = value - limit if spec.compare in (">=", ">") else limit - value
    ok = {">=": margin >= 0, ">": margin > 0, "<=": margin >= 0, "<": margin > 0}[spec.compare]
    if math.isinf(value):
        margin = math.inf if ok else -math.inf
    return _Item(hit.label, value, ok, margin, hit=hit)


def _aggregate(spec: RequirementSpec, items: list[_Item]) -> tuple[Verdict, _Item | None]:
    """The verdict and the item shown: the aggregate value, or the worst item for `all`.

    A pass whose margin is smaller than its uncertainty is FLAGGED (shown in preference to a clean pass).
    """
    verdict, shown = _aggregate_values(spec, items)
    if verdict == "PASS":
        flagged = [i for i in items if i.flagged]
        if flagged:
            return "FLAGGED", min(flagged, key=lambda i: i.margin if i.margin is not None else math.inf)
    return verdict, shown


def _aggregate_values(spec: RequirementSpec, items: list[_Item]) -> tuple[Verdict, _Item | None]:
    present = [i for i in items if i.ok is not None]
    missing = len(present) < len(items)
    if not present:
        return "OPEN", None
    if spec.aggregate == "all":
        # The item shown: a failing one first, then the one with the least margin.
        worst = min(present, key=lambda i: (i.ok, i.margin if i.margin is not None else math.inf))
        if not worst.ok:
            return "FAIL", worst
        return ("OPEN" if missing else "PASS"), worst
    pick = min if spec.aggregate == "min" else max
    chosen = pick(present, key=lambda i: i.value)
    if not missing:
        return ("PASS" if chosen.ok else "FAIL"), chosen
    # Values not present could only push the aggregate further in its direction (lower for min, higher for
    # max): that settles a failure of `>=` on a minimum, but leaves a pass open (and the reverse for `<=`).
    further_hurts = (spec.aggregate == "min") == (spec.compare in (">=", ">"))
    if chosen.ok:
        return ("OPEN" if further_hurts else "PASS"), chosen
    return ("FAIL" if further_hurts else "OPEN"), chosen


def _with_unit(text: str, unit: str) -> str:
    return f"{text} {unit}" if unit and text != MISSING else text


def _number(value: Any, unit: str, *, difference: bool = False, digits: int = 4) -> tuple[str, str]:
    """A value in the engineering unit of its SI unit (bar, mm, L/min, kN, ...) and that unit."""
    number = as_number(value)
    if number is None or unit not in ENGINEERING:
        return fmt(value, digits), unit
    eng, factor, offset = ENGINEERING[unit]
    return fmt(number * factor + (0.0 if difference else offset), digits), eng


def _shown(value: Any, unit: str, *, difference: bool = False, digits: int = 4) -> str:
    return _with_unit(*_number(value, unit, difference=difference, digits=digits))


def _range(low: Any, high: Any, unit: str, brackets: str = "[]") -> str:
    (lo, eng), (hi, _) = _number(low, unit), _number(high, unit)
    return _with_unit(f"{brackets[0]}{lo}, {hi}{brackets[1]}", eng)


def _uncertainty(spec: RequirementSpec, item: _Item | None, unit: str) -> str:
    if spec.uncertainty is None or item is None or item.hit is None or item.hit.parent is None:
        return MISSING
    if item.u is not None:
        return "± " + _shown(item.u, unit, difference=True, digits=3) + " (95 %)"
    fields = [item.hit.parent.get(name) for name in spec.uncertainty]
    if any(as_number(f) is None for f in fields):
        return MISSING
    if len(fields) == 1:
        return "± " + _shown(fields[0], unit, difference=True)
    return "95 % CI " + _range(fields[0], fields[1], unit)


def _limit_text(spec: RequirementSpec, item: _Item | None, unit: str) -> str:
    if spec.compare in ("within", "inside", "agrees"):
        if spec.band is None and spec.compare == "within":
            low, high = spec.limit  # type: ignore[misc]
        elif item is not None and item.low is not None:
            low, high = item.low, item.high
        elif spec.compare == "agrees":
            return f"{spec.reference} ± U"
        else:
            return ("inside " if spec.compare == "inside" else "within ") + " .. ".join(spec.band or ())
        if spec.compare == "agrees":
            return f"{spec.reference} ± U: " + _range(low, high, unit)
        return ("strictly inside " if spec.compare == "inside" else "") + _range(
            low, high, unit, "()" if spec.compare == "inside" else "[]")
    if spec.compare == "==":
        return f"= {fmt(spec.limit)}"
    symbol = spec.compare.replace(">=", "≥").replace("<=", "≤")
    if spec.interval is not None:
        return f"{symbol} {fmt(spec.limit)} %"
    return f"{symbol} {_shown(spec.limit, unit)}"


def evaluate_one(
    spec: RequirementSpec, paths: Sequence[SummaryPath], folders: Sequence[Folder]
) -> RequirementResult:
    kinds = sorted({p.kind for p in paths})
    available = [f for f in folders if f.kind in kinds]
    source = "; ".join(str(p) for p in paths)
    if not available:
        note = f"no {' or '.join(repr(k) for k in kinds)} result folder given"
        return RequirementResult(spec.id, spec.text, _limit_text(spec, None, spec.unit), MISSING, MISSING,
                                 MISSING, "OPEN", source, note)
    hits = [
        hit
        for p in paths
        for hit in resolve_path(p, [(f.name, f.summary) for f in folders if f.kind == p.kind])
    ]
    items = [_check(spec, hit) for hit in hits]
    verdict, shown = _aggregate(spec, items)
    parent_unit = (shown.hit.parent or {}).get("unit", "") if shown and shown.hit else ""
    unit = spec.unit or (parent_unit if isinstance(parent_unit, str) else "")
    value, margin = _value_and_margin(spec, shown, unit)
    names = sorted({f.name for f in available})
    evidence = f"from {' and '.join(kinds)} folder{'s' if len(names) > 1 else ''} {', '.join(names)}"
    return RequirementResult(
        spec.id, spec.text, _limit_text(spec, shown, unit), value, margin, _uncertainty(spec, shown, unit),
        verdict, source, _notes(spec, items), evidence,
    )


def _value_and_margin(spec: RequirementSpec, shown: _Item | None, unit: str) -> tuple[str, str]:
    """The Value and Margin cells: the item shown (with its label) and its margin, signed."""
    if shown is None:
        return MISSING, MISSING
    label = f" ({shown.label})" if shown.label else ""
    value = f"{fmt(shown.value)} %{label}" if spec.interval is not None else _shown(shown.value, unit) + label
    if shown.margin is None:
        return value, MISSING
    sign = "+" if shown.margin >= 0 else ""
    if spec.compare in ("within", "inside"):
        return value, f"{sign}{fmt(shown.margin, 3)} % of half band"
    if spec.interval is not None:
        return value, f"{sign}{fmt(shown.margin, 3)} %"
    return value, sign + _shown(shown.margin, unit, difference=True, digits=3)


def _notes(spec: RequirementSpec, items: list[_Item]) -> str:
    """How many values the verdict rests on, how many were not present, which fail or are flagged."""
    notes = []
    not_present = sum(1 for i in items if i.ok is None)
    if not items:
        return "no value found"
    if not_present:
        notes.append(f"{not_present} of {len(items)} values not present")
    if spec.aggregate != "all":
        notes.append(f"{spec.aggregate} of {len(items)} values")
    elif len(items) > 1:
        notes.append(f"worst of {len(items)} values")
    failing = [i.label or "the value" for i in items if i.ok is False]
    if failing and len(items) > 1:
        notes.append("failing: " + ", ".join(failing))
    flagged = [i.label or "the value" for i in items if i.flagged]
    if flagged:
        notes.append("margin inside its uncertainty: " + ", ".join(flagged))
    return "; ".join(notes)


def evaluate(requirements: RequirementSet, folders: Sequence[Folder]) -> tuple[RequirementResult, ...]:
    """Evaluate every requirement against the result folders, in the file's order.

    A requirement with `only_if_given` whose kinds have no folder among `folders` does not apply to this document
    and is left out (a calibration report is not OPEN for want of a fleet prognosis).
    """
    kinds = {f.kind for f in folders}
    return tuple(
        evaluate_one(spec, requirements.paths[spec.id], folders) for spec in requirements.specs
        if not spec.only_if_given or any(p.kind in kinds for p in requirements.paths[spec.id])
    )
