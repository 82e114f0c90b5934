"""Test scenarios: position-command segments plus bench conditions, turned into `InputSignals`.

Built-in scenarios: `step`, `sine`, `ramp` and `bench-sequence` (the seed's on-ground test sequence, section 3.2:
the actuator is slowly pressurised while a slow position ramp is commanded, brought back to its mechanical zero,
then driven by a repeating sequence of sinusoids of several amplitudes and frequencies, steps and ramps).

A scenario file (TOML) has this schema; every key is optional except the segments, unknown keys are an error::

    name = "leak check"                # free text
    duration_s = 30.0                  # total; the last segment is held (or the list cut) to fit
    supply_pressure_bar = 346.0        # ABSOLUTE supply pressure at the start (default 345 bar gauge)
    return_pressure_bar = 5.0          # absolute
    load_force_kN = 0.0                # positive resists extension
    oil_temperature_degC = 40.0
    restrictor_area_mm2 = 0.0          # bench by-pass restrictor (leakage injection), 0 = closed
    leakage = "3.03 L/min @ 270 bar"   # internal leakage of the piston seal: a seal gap ("23.4 um") or a flow
                                       # at 270 bar unless '@ ...' says otherwise (workbench.model.leakage),
                                       # converted at oil_temperature_degC; a bare number is a gap in m
    lane_1_health = 1.0                # controller lane 1: 1 = healthy, 0 = failed (for the whole run)
    lane_2_health = 1.0

    [[segment]]
    type = "ramp"                      # hold | step | ramp | sine
    amplitude_mm = 10.0                # hold: ignored; step/ramp: target position; sine: amplitude
    duration_s = 5.0
    supply_pressure_bar = 300.0        # optional: supply ramps linearly to this over the segment
    load_force_kN = 10.0               # optional: load ramps linearly to this over the segment

    [[segment]]
    type = "sine"
    amplitude_mm = 2.0
    frequency_hz = 1.0                 # sine only; oscillates about the position the segment starts at
    duration_s = 4.0

Steps have a raised-cosine edge of `rise_time_s` (default 5 ms) so the stiff integrators see a smooth command.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from bench_data.errors import BadInputError
from bench_data.tomlfile import read_toml, validation_message
from workbench.simulation.inputs import DEFAULT_INPUTS, InputSignals, knot_grid, smooth_step

BUILTIN_SCENARIOS = ("step", "sine", "ramp", "bench-sequence")
#: Default duration (s) of each built-in scenario.
DEFAULT_DURATION = {"step": 1.0, "sine": 4.0, "ramp": 4.0, "bench-sequence": 60.0}
#: Knot spacing of the generated command (s): finer than any step edge, so the raised cosine is resolved.
KNOT_SPACING = 5e-4
_DEFAULT_RISE = 5e-3  # s


class SegmentSpec(BaseModel):
    """One segment of a scenario file (engineering units in the key names)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["hold", "step", "ramp", "sine"]
    duration_s: float = Field(gt=0)
    amplitude_mm: float = 0.0
    frequency_hz: float = Field(default=0.0, ge=0)
    rise_time_s: float = Field(default=_DEFAULT_RISE, ge=0)
    supply_pressure_bar: float | None = Field(default=None, ge=0)
    load_force_kN: float | None = None  # noqa: N815 (unit spelling kN)


class ScenarioSpec(BaseModel):
    """A scenario file."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = ""
    duration_s: float | None = Field(default=None, gt=0)
    supply_pressure_bar: float = Field(default=DEFAULT_INPUTS["supply_pressure"] / 1e5, ge=0)
    return_pressure_bar: float = Field(default=DEFAULT_INPUTS["return_pressure"] / 1e5, ge=0)
    load_force_kN: float = 0.0  # noqa: N815 (unit spelling kN)
    oil_temperature_degC: float = Field(  # noqa: N815 (unit spelling degC)
        default=DEFAULT_INPUTS["oil_temperature"] - 273.15, gt=-60, lt=200
    )
    restrictor_area_mm2: float = Field(default=0.0, ge=0)
    leakage: str | float | None = None  # the one leakage vocabulary (workbench.model.leakage.read_leakage)
    lane_1_health: float = Field(default=1.0, ge=0, le=1)  # controller lanes: 1 healthy, 0 failed (whole run)
    lane_2_health: float = Field(default=1.0, ge=0, le=1)
    segment: list[SegmentSpec] = Field(min_length=1)


@dataclass(frozen=True)
class Segment:
    """A segment in SI units: `kind` hold/step/ramp/sine, `amplitude` m, `frequency` Hz, `duration` s."""

    kind: str
    duration: float
    amplitude: float = 0.0
    frequency: float = 0.0
    rise_time: float = _DEFAULT_RISE
    supply_pressure: float | None = None  # Pa, reached linearly at the end of the segment
    load_force: float | None = None  # N, reached linearly at the end of the segment

    def command(self, tau: np.ndarray, start: float) -> np.ndarray:
        """Position command (m) at times `tau` from the start of the segment, starting from `start`."""
        if self.kind == "hold":
            return np.full_like(tau, start)
        if self.kind == "step":
            return start + smooth_step(tau, 0.0, self.amplitude - start, min(self.rise_time, self.duration))
        if self.kind == "ramp":
            return start + (self.amplitude - start) * np.clip(tau / self.duration, 0.0, 1.0)
        if self.kind == "sine":
            return start + self.amplitude * np.sin(2 * np.pi * self.frequency * tau)
        raise ValueError(f"unknown segment type {self.kind!r}")

    def end(self, start: float) -> float:
        return float(self.command(np.array([self.duration]), start)[0])


@dataclass(frozen=True)
class Scenario:
    """A position-command profile (segments) under bench conditions (SI)."""

    name: str
    segments: tuple[Segment, ...]
    supply_pressure: float = DEFAULT_INPUTS["supply_pressure"]
    return_pressure: float = DEFAULT_INPUTS["return_pressure"]
    load_force: float = DEFAULT_INPUTS["load_force"]
    oil_temperature: float = DEFAULT_INPUTS["oil_temperature"]
    restrictor_area: float = DEFAULT_INPUTS["restrictor_area"]
    description: str = ""
    extra_inputs: dict[str, float] = field(default_factory=dict)
    leakage: str | float | None = None  # the seal's leakage as written in the file (see `scenario_leakage`)

    @property
    def duration(self) -> float:
        return float(sum(s.duration for s in self.segments))

    def with_duration(self, duration: float) -> Scenario:
        """The same scenario cut or extended (by holding the last position) to `duration` seconds."""
        kept: list[Segment] = []
        t = 0.0
        for seg in self.segments:
            if t + seg.duration >= duration - 1e-12:
                kept.append(_replace(seg, duration=duration - t))
                return _replace(self, segments=tuple(s for s in kept if s.duration > 1e-12))
            kept.append(seg)
            t += seg.duration
        kept.append(Segment("hold", duration - t))
        return _replace(self, segments=tuple(kept))

    def inputs(self, spacing: float = KNOT_SPACING) -> InputSignals:
        """The scenario as input signals with knots at most `spacing` apart (a spline through them)."""
        t = knot_grid(self.duration, spacing)
        edges = np.concatenate([[0.0], np.cumsum([s.duration for s in self.segments])])
        cmd = np.zeros_like(t)
        supply = np.full_like(t, self.supply_pressure)
        load = np.full_like(t, self.load_force)
        pos, ps, fl = 0.0, self.supply_pressure, self.load_force
        for seg, t0, t1 in zip(self.segments, edges[:-1], edges[1:], strict=True):
            inside = (t >= t0) & (t <= t1)
            tau = t[inside] - t0
            cmd[inside] = seg.command(tau, pos)
            frac = np.clip(tau / seg.duration, 0.0, 1.0)
            if seg.supply_pressure is not None:
                supply[inside] = ps + (seg.supply_pressure - ps) * frac
                ps = seg.supply_pressure
            else:
                supply[inside] = ps
            if seg.load_force is not None:
                load[inside] = fl + (seg.load_force - fl) * frac
                fl = seg.load_force
            else:
                load[inside] = fl
            pos = seg.end(pos)
        values = {
            "position_command": cmd, "supply_pressure": supply, "load_force": load,
            "return_pressure": self.return_pressure, "oil_temperature": self.oil_temperature,
            "restrictor_area": self.restrictor_area, **self.extra_inputs,
        }
        return InputSignals(t, values)


def _replace(obj, **changes):
    return dataclasses.replace(obj, **changes)


def _bench_block(stroke_mm: float) -> list[Segment]:
    """One repetition of the on-ground stimuli: sines of several amplitudes/frequencies, steps and ramps.

    Amplitudes are fractions of the half-stroke so the sequence suits any actuator size; the frequencies span the
    position loop's pass band (0.5 Hz) to near its bandwidth (5 Hz).
    """
    a = stroke_mm * 1e-3
    return [
        Segment("sine", 4.0, amplitude=0.20 * a, frequency=0.5),
        Segment("sine", 3.0, amplitude=0.10 * a, frequency=2.0),
        Segment("sine", 2.0, amplitude=0.04 * a, frequency=5.0),
        Segment("step", 1.5, amplitude=0.25 * a),
        Segment("step", 1.5, amplitude=-0.25 * a),
        Segment("step", 1.0, amplitude=0.0),
        Segment("ramp", 2.5, amplitude=0.40 * a),
        Segment("ramp", 2.5, amplitude=0.0),
        Segment("hold", 0.5),
    ]


def builtin_scenario(name: str, duration: float | None = None, *, half_stroke: float = 0.025) -> Scenario:
    """A built-in scenario (`BUILTIN_SCENARIOS`), `duration` s long (its default when None).

    `half_stroke` (m) sizes the amplitudes: steps of 20 %, ramps to 40 %, sines of 4-20 % of the half-stroke.
    """
    if name not in BUILTIN_SCENARIOS:
        raise BadInputError("scenario", f"unknown scenario {name!r} (use {', '.join(BUILTIN_SCENARIOS)} or a "
                                          "FILE.toml)")
    duration = DEFAULT_DURATION[name] if duration is None else float(duration)
    if not duration > 0:
        raise BadInputError("duration", "must be positive")
    hs_mm = half_stroke * 1e3
    if name == "step":
        segs = [Segment("hold", 0.1), Segment("step", duration, amplitude=0.2 * half_stroke)]
    elif name == "sine":
        segs = [Segment("sine", duration, amplitude=0.1 * half_stroke, frequency=1.0)]
    elif name == "ramp":
        segs = [Segment("ramp", duration / 2, amplitude=0.4 * half_stroke), Segment("ramp", duration / 2)]
    else:
        segs = _bench_sequence(duration, hs_mm)
    # The bench sequence starts at 10 % supply and pressurises slowly (seed, section 3.2).
    start_supply = DEFAULT_INPUTS["supply_pressure"] * (0.1 if name == "bench-sequence" else 1.0)
    scen = Scenario(name, tuple(segs), supply_pressure=start_supply, description=_DESCRIPTIONS[name])
    return scen.with_duration(duration)


def _bench_sequence(duration: float, half_stroke_mm: float) -> list[Segment]:
    """Pressurisation with a slow ramp (10 % to 100 % supply in 5 s, command to 30 % stroke and back), then the
    repeating block until `duration`."""
    supply = DEFAULT_INPUTS["supply_pressure"]
    a = half_stroke_mm * 1e-3
    segs = [
        Segment("ramp", 5.0, amplitude=0.3 * a, supply_pressure=supply),
        Segment("ramp", 3.0, amplitude=0.0),
        Segment("hold", 1.0),
    ]
    block = _bench_block(half_stroke_mm)
    block_len = sum(s.duration for s in block)
    for _ in range(math.ceil(max(duration - 9.0, 0.0) / block_len)):
        segs.extend(block)
    return segs


_DESCRIPTIONS = {
    "step": "step of 20 % half-stroke after 0.1 s",
    "sine": "1 Hz sine of 10 % half-stroke",
    "ramp": "ramp to 40 % half-stroke and back",
    "bench-sequence": "seed's on-ground sequence: pressurisation with slow ramp, back to zero, repeating sines "
                      "(0.5/2/5 Hz), steps and ramps",
}


def load_scenario_file(path: str | Path) -> Scenario:
    """Read a scenario TOML file (schema in the module docstring). Bad content -> `BadInputError`."""
    path = Path(path)
    data = read_toml(path, what="scenario")
    try:
        spec = ScenarioSpec.model_validate(data)
    except ValidationError as err:
        raise BadInputError(str(path), validation_message(err)) from None
    if spec.leakage is not None:
        from workbench.model.leakage import read_leakage

        read_leakage(spec.leakage, f"{path}: leakage")  # a bad spelling is refused before anything is built
    return scenario_from_spec(spec, default_name=path.stem)


def scenario_from_spec(spec: ScenarioSpec, default_name: str = "scenario") -> Scenario:
    segs = tuple(
        Segment(
            s.type, s.duration_s, amplitude=s.amplitude_mm * 1e-3, frequency=s.frequency_hz,
            rise_time=s.rise_time_s,
            supply_pressure=None if s.supply_pressure_bar is None else s.supply_pressure_bar * 1e5,
            load_force=None if s.load_force_kN is None else s.load_force_kN * 1e3,
        )
        for s in spec.segment
    )
    scen = Scenario(
        spec.name or default_name, segs, supply_pressure=spec.supply_pressure_bar * 1e5,
        return_pressure=spec.return_pressure_bar * 1e5, load_force=spec.load_force_kN * 1e3,
        oil_temperature=spec.oil_temperature_degC + 273.15, restrictor_area=spec.restrictor_area_mm2 * 1e-6,
        extra_inputs={name: value for name in ("lane_1_health", "lane_2_health")
                      if (value := getattr(spec, name)) != DEFAULT_INPUTS[name]},
        leakage=spec.leakage,
    )
    return scen.with_duration(spec.duration_s) if spec.duration_s else scen


def resolve_scenario(name_or_path: str, duration: float | None = None, *, half_stroke: float = 0.025) -> Scenario:
    """A built-in scenario by name, or a scenario file (`*.toml`), optionally cut/extended to `duration` s."""
    if name_or_path.endswith(".toml"):
        scen = load_scenario_file(name_or_path)
        return scen.with_duration(duration) if duration else scen
    return builtin_scenario(name_or_path, duration, half_stroke=half_stroke)


def scenario_leakage(scen: Scenario, params, where: str = "scenario: leakage"):
    """The scenario file's `leakage` as a `workbench.model.leakage.LeakageLevel` converted by the model's leak
    law with `params` at the scenario's oil temperature (None when the scenario sets none). Its `gap` is the
    h_leak the simulation runs with; `describe()` is the line to echo.

    Raises
    ------
    BadInputError
        Naming `where`, for a bad spelling or a flow beyond the seal model.
    """
    if scen.leakage is None:
        return None
    from workbench.model.leakage import parse_leakage

    return parse_leakage(scen.leakage, params, temperature=scen.oil_temperature, where=where)


def segments_summary(segments: Sequence[Segment]) -> list[dict]:
    """The segments as plain dicts in engineering units (for manifests and summaries)."""
    return [
        {"type": s.kind, "duration_s": s.duration, "amplitude_mm": s.amplitude * 1e3, "frequency_hz": s.frequency}
        for s in segments
    ]


def half_stroke(params, default: float = 0.025) -> float:
    """Half stroke (m) of the actuator, to size the built-in scenarios; `default` if the table has none."""
    for name in ("stroke_half", "half_stroke"):
        if name in params:
            return float(params[name])
    return default
