"""Validation of a `BenchRun`: structure, time base, finite values, physical ranges, metadata.

Every problem is one line naming the file, the channel or the key and what is wrong. `validate_run(run)` raises
the first as `BadInputError` (exit code 2 on the command line); `validate_run(run, strict=False)` returns them all
(`workbench bench inspect` shows them as the run's verdict).

Rules (numbers in SI inside, shown in engineering units):

- required channels: `bench_data.run.REQUIRED_CHANNELS` (time, position_command, rod_position); every channel
  name is in the vocabulary, 1-D, as long as `time`; at least two samples;
- time strictly increasing (no duplicates, never backwards) and without gaps: no step longer than `GAP_FACTOR`
  times the median step;
- no NaN or infinite value in any channel;
- absolute pressures (p1, p2, supply, return) not negative and no pressure (delta_p included) beyond
  `MAX_PRESSURE` in magnitude (a unit mistake, e.g. psi read as bar);
- rod position and position command within +-stroke/2 (positions are measured from mid-stroke, the mechanical
  zero of the seed's bench), with stroke from `metadata.extra["stroke"]` (m, or text with a unit) or
  `DEFAULT_STROKE`, plus `STROKE_MARGIN`;
- oil temperature (channel and metadata) within `OIL_TEMPERATURE_RANGE`;
- coil currents within +-`MAX_COIL_CURRENT`;
- the median sample interval within `SAMPLE_INTERVAL_RANGE`;
- where `delta_p`, `p1` and `p2` all exist, the median of |delta_p - (p1 - p2)| at most `DELTA_P_MISMATCH`
  (the median, so a transient seen differently by transducers of different bandwidth does not count);
- metadata: supply fraction within `SUPPLY_FRACTION_RANGE`, load fraction within 0-1, nominal supply pressure
  positive, leakage setting not negative, a declared sample rate positive and within 1 % of the time stamps'.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from bench_data.channels import CHANNELS
from bench_data.errors import BadInputError
from bench_data.run import REQUIRED_CHANNELS, BenchRun

#: A time step longer than this many median steps is a gap (lost samples); acquisition jitter stays well below.
GAP_FACTOR = 1.5
#: Full stroke when the metadata gives none, m. Plausible for a wide-body aileron/elevator EHSA (the seed gives
#: no stroke; A330/A350-class primary actuators have roughly 80-120 mm).
DEFAULT_STROKE = 0.100
#: Relative overtravel allowed beyond +-stroke/2 (LVDT calibration offsets at the mechanical stops).
STROKE_MARGIN = 0.02
#: Largest plausible pressure magnitude, Pa (1000 bar: twice the proof pressure of a 345 bar system).
MAX_PRESSURE = 1000e5
#: Plausible oil temperatures, K (-40 degC cold soak to 150 degC, beyond any hydraulic fluid's rating).
OIL_TEMPERATURE_RANGE = (233.15, 423.15)
#: Supply fraction of nominal accepted on a bench run (the seed's bench: 0.85-1.00).
SUPPLY_FRACTION_RANGE = (0.5, 1.1)

#: Largest plausible torque-motor coil current, A: 5x the ~100 mA upper end of aerospace servo-valve rated
#: currents (typically 8-100 mA; the seed's class of valve runs at ~10 mA, as the reference campaign shows).
#: Catches a unit mistake (10 mA stored as 10 A).
MAX_COIL_CURRENT = 0.5
#: Plausible median sample intervals, s: 1 us (1 MHz, beyond any hydraulic bench acquisition) to 10 s.
SAMPLE_INTERVAL_RANGE = (1e-6, 10.0)
#: Largest median disagreement of the differential transducer with p1 - p2, Pa: 10 bar, against combined
#: +-0.5 % full-scale errors of three ~400 bar transducers (6 bar); the reference campaign shows 0.22 bar.
#: A delta_p of the wrong sign or from another channel disagrees by tens of bar.
DELTA_P_MISMATCH = 10e5

_ABSOLUTE_PRESSURES = ("p1", "p2", "supply_pressure", "return_pressure")
_PRESSURES = (*_ABSOLUTE_PRESSURES, "delta_p")
_STROKE_CHANNELS = ("position_command", "rod_position")


@dataclass(frozen=True)
class Problem:
    """One validation problem: where (file, channel or key) and what is wrong."""

    where: str
    what: str

    def __str__(self) -> str:
        return f"{self.where}: {self.what}"

    def error(self) -> BadInputError:
        return BadInputError(self.where, self.what)


def validate_run(run: BenchRun, where: str | None = None, strict: bool = True) -> list[Problem]:
    """Check a run. Raises the first problem as `BadInputError` if `strict`, else returns all problems.

    `where` names the run in messages (default: its source file, else "run").
    """
    where = where or run.metadata.source_file or "run"
    problems = structure_problems(run, where)
    if not problems:  # value checks need a sound structure
        problems = list(_value_problems(run, where))
    if not problems:  # relations between channels need finite, ordered values
        problems = list(_plausibility_problems(run, where))
    problems += list(_metadata_problems(run, where))
    if strict and problems:
        raise problems[0].error()
    return problems


def structure_problems(
    run: BenchRun, where: str, required: tuple[str, ...] = REQUIRED_CHANNELS
) -> list[Problem]:
    """Names, shapes and lengths: what any writer needs (`write_run` refuses a run with these, `time` required)."""
    problems = []
    missing = [name for name in required if name not in run.channels]
    if missing:
        plural = "s" if len(missing) > 1 else ""
        problems.append(Problem(where, f"missing required channel{plural} {', '.join(missing)}"))
    for name, values in run.channels.items():
        if name not in CHANNELS:
            problems.append(Problem(f"{where}: channel {name}", "not a channel of the vocabulary"))
        elif values.ndim != 1:
            problems.append(Problem(f"{where}: channel {name}", f"expected 1-D values, got shape {values.shape}"))
    if "time" in run.channels and run.channels["time"].ndim == 1:
        n = len(run.channels["time"])
        for name, values in run.channels.items():
            if values.ndim == 1 and len(values) != n:
                problems.append(Problem(f"{where}: channel {name}", f"has {len(values)} samples, time has {n}"))
        if n == 0:
            problems.append(Problem(where, "no samples"))
        elif n == 1:
            problems.append(Problem(where, "only 1 sample (need at least 2)"))
    return problems


def _eng(name: str, value: float) -> str:
    """A value of a vocabulary channel in its engineering unit, for messages."""
    from bench_data.units import from_si

    channel = CHANNELS[name]
    return f"{float(from_si(value, channel.eng_unit)):g} {channel.eng_unit}"


def _first(mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if len(hits) else None


def _value_problems(run: BenchRun, where: str) -> Iterator[Problem]:
    time = run.time
    for name, values in run.channels.items():
        here = f"{where}: channel {name}"
        bad = _first(~np.isfinite(values))
        if bad is not None:
            kind = "NaN" if math.isnan(values[bad]) else "infinite value"
            at = f" (t = {time[bad]:g} s)" if name != "time" and math.isfinite(time[bad]) else ""
            yield Problem(here, f"{kind} at sample {bad}{at}")
        elif name == "time":
            yield from time_problems(values, here)
        else:
            yield from _range_problems(run, name, values, where)


def time_problems(time: np.ndarray, where: str) -> Iterator[Problem]:
    """Duplicates, steps backwards and gaps of a finite time vector (the readers check each time base too)."""
    step = np.diff(time)
    back = _first(step < 0)
    if back is not None:
        yield Problem(where, f"goes backwards at sample {back + 1} ({time[back]:g} s -> {time[back + 1]:g} s)")
        return
    dup = _first(step == 0)
    if dup is not None:
        yield Problem(where, f"duplicate time stamp {time[dup]:g} s at sample {dup + 1}")
        return
    median = float(np.median(step)) if len(step) else 0.0
    gap = _first(step > GAP_FACTOR * median)
    if gap is not None:
        yield Problem(
            where, f"gap of {step[gap]:g} s after t = {time[gap]:g} s (median step {median:g} s)"
        )


def _range_problems(run: BenchRun, name: str, values: np.ndarray, where: str) -> Iterator[Problem]:
    here = f"{where}: channel {name}"
    check: Callable[[np.ndarray], np.ndarray] | None = None
    limit = ""
    negative = _first(values < 0) if name in _ABSOLUTE_PRESSURES else None
    if negative is not None:
        yield Problem(here, f"negative absolute pressure {_eng(name, values[negative])} at sample {negative}")
        return
    if name in _PRESSURES:
        check, limit = (lambda v: np.abs(v) > MAX_PRESSURE), f"beyond {_eng(name, MAX_PRESSURE)} (check the unit)"
    elif name in _STROKE_CHANNELS:
        stroke = stroke_of(run, where)
        half = 0.5 * stroke * (1 + STROKE_MARGIN)
        check, limit = (lambda v: np.abs(v) > half), f"beyond the stroke (+-{_eng(name, stroke / 2)})"
    elif name in ("coil_current_1", "coil_current_2"):
        check = lambda v: np.abs(v) > MAX_COIL_CURRENT  # noqa: E731
        limit = f"beyond +-{_eng(name, MAX_COIL_CURRENT)} (check the unit)"
    elif name == "oil_temperature":
        lo, hi = OIL_TEMPERATURE_RANGE
        check = lambda v: (v < lo) | (v > hi)  # noqa: E731
        limit = f"outside {_eng(name, lo)} to {_eng(name, hi)} (check the unit)"
    if check is not None:
        i = _first(check(values))
        if i is not None:
            yield Problem(here, f"{_eng(name, values[i])} at sample {i} is {limit}")


def _plausibility_problems(run: BenchRun, where: str) -> Iterator[Problem]:
    """Sample interval, and delta_p against p1 - p2 (module docstring)."""
    step = float(np.median(np.diff(run.time)))
    lo, hi = SAMPLE_INTERVAL_RANGE
    if not lo <= step <= hi:
        yield Problem(f"{where}: channel time", f"median sample interval {step:g} s is outside {lo:g}-{hi:g} s "
                                                "(check the time unit)")
    if all(name in run.channels for name in ("delta_p", "p1", "p2")):
        c = run.channels
        mismatch = float(np.median(np.abs(c["delta_p"] - (c["p1"] - c["p2"]))))
        if mismatch > DELTA_P_MISMATCH:
            yield Problem(f"{where}: channel delta_p",
                          f"disagrees with p1 - p2 by {mismatch / 1e5:.3g} bar (median), more than "
                          f"{DELTA_P_MISMATCH / 1e5:g} bar (wrong sign, channel or unit?)")


def stroke_of(run: BenchRun, where: str) -> float:
    """Full stroke of the run's actuator, m: `metadata.extra["stroke"]` or `DEFAULT_STROKE`."""
    from bench_data.units import parse_quantity

    value = run.metadata.extra.get("stroke", DEFAULT_STROKE)
    here = f"{where}: metadata key extra.stroke"
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise BadInputError(here, f"expected a length, got {value!r}")
    stroke = parse_quantity(value, "m", here) if isinstance(value, str) else float(value)
    if not (math.isfinite(stroke) and stroke > 0):
        raise BadInputError(here, f"must be a positive length, got {value!r}")
    return stroke


def _metadata_problems(run: BenchRun, where: str) -> Iterator[Problem]:
    meta = run.metadata

    def key(name: str) -> str:
        return f"{where}: metadata key {name}"

    lo, hi = SUPPLY_FRACTION_RANGE
    if not lo <= meta.supply_fraction <= hi:
        yield Problem(key("supply_fraction"), f"{meta.supply_fraction:g} is outside {lo:g}-{hi:g}")
    if not 0.0 <= meta.load_fraction <= 1.0:
        yield Problem(key("load_fraction"), f"{meta.load_fraction:g} is outside 0-1 (fraction of stall load)")
    if not meta.nominal_supply_pressure > 0:
        yield Problem(key("nominal_supply_pressure"), f"{meta.nominal_supply_pressure:g} Pa is not positive")
    if not meta.leakage_setting >= 0:
        yield Problem(key("leakage_setting"), f"{meta.leakage_setting:g} m^3/s is negative")
    tlo, thi = OIL_TEMPERATURE_RANGE
    if math.isfinite(meta.oil_temperature) and not tlo <= meta.oil_temperature <= thi:
        yield Problem(key("oil_temperature"), f"{meta.oil_temperature:g} K is outside {tlo:g}-{thi:g} K")
    elif not math.isnan(meta.oil_temperature) and not math.isfinite(meta.oil_temperature):
        yield Problem(key("oil_temperature"), "is infinite")
    rate = meta.sample_rate
    if not math.isnan(rate):
        if not (math.isfinite(rate) and rate > 0):
            yield Problem(key("sample_rate"), f"{rate:g} Hz is not a positive rate")
        elif "time" in run.channels and len(run.time) > 1:
            from bench_data.run import measured_sample_rate

            measured = measured_sample_rate(run.time)
            if math.isfinite(measured) and abs(measured - rate) > 0.01 * rate:
                what = f"declares {rate:g} Hz but the time stamps give {measured:.6g} Hz"
                yield Problem(key("sample_rate"), what)
    sha = meta.source_sha256
    if sha and not (len(sha) == 64 and all(c in "0123456789abcdef" for c in sha)):
        yield Problem(key("source_sha256"), "is not a hex SHA-256 digest")
