"""A sweep: factors, a design, responses and the shared setup; read from a TOML file or built in Python.

A sweep file (unknown keys are an error; everything is validated before anything runs)::

    name = "bench grid"
    seed = 0                                  # seeds the space-filling designs
    responses = ["f_HALeak"]                  # built-ins or module:qualname

    [setup]
    scenario = "leak-check"                   # leak-check, step, sine, ramp, bench-sequence
    duration_s = 5.0
    method = "ida"                            # simulation method (workbench.simulation.simulate)
    rtol = 1e-6
    rate_hz = 1000.0
    signals = []                              # model outputs kept per point (signals.parquet)
    parameters = { oil_viscosity_40C = "14.3 cSt" }   # h_leak in the leakage vocabulary ("3 L/min", "23.4 um")
    options = { window_s = "1 s", speed_threshold = "2 mm/s", settle_s = "1 s" }

    [[factor]]
    name = "supply"                           # a parameter, fault, condition or scenario setting
    unit = "%"
    levels = [85, 90, 95, 100]                # or low = ..., high = ...

    [design]
    type = "full-factorial"                   # see workbench.doe.designs.DESIGNS
    # n = 32, optimization = "random-cd", generator = "a b ab", center = [1, 1], alpha = "orthogonal",
    # face = "ccf", rows = [[85, 0], [100, 30]]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from bench_data.errors import BadInputError
from bench_data.tomlfile import read_toml
from workbench.doe.designs import DESIGNS, Design
from workbench.doe.factors import Factor, make_factor


class FactorSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1)
    unit: str = ""
    levels: list[float | str] = Field(default_factory=list)
    low: float | str | None = None  # text only for a leakage factor ("3 L/min @ 200 bar", "23.4 um")
    high: float | str | None = None
    target: str | None = None
    kind: Literal["parameter", "fault", "condition", "scenario"] | None = None


class DesignSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal[DESIGNS]  # type: ignore[valid-type]
    n: int | None = Field(default=None, ge=2)
    optimization: Literal["random-cd", "lloyd", "none"] = "random-cd"
    generator: str | None = None
    center: list[int] = Field(default_factory=lambda: [1, 1])
    alpha: Literal["orthogonal", "rotatable"] = "orthogonal"
    face: Literal["ccc", "cci", "ccf"] = "ccf"
    rows: list[list[float | str]] = Field(default_factory=list)


class SetupSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    scenario: str = "leak-check"
    duration_s: float | None = Field(default=None, gt=0)
    method: str = "ida"
    rtol: float = Field(default=1e-6, gt=0, lt=1)
    rate_hz: float = Field(default=1000.0, gt=0)
    signals: list[str] = Field(default_factory=list)
    parameters: dict[str, str | float] = Field(default_factory=dict)
    options: dict[str, str | float] = Field(default_factory=dict)


class SweepSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "sweep"
    seed: int = 0
    responses: list[str] = Field(min_length=1)
    setup: SetupSpec = Field(default_factory=SetupSpec)
    factor: list[FactorSpec] = Field(min_length=1)
    design: DesignSpec


_OPTION_UNITS = {"window_s": "s", "speed_threshold": "m/s", "settle_s": "s"}


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: its design (factors and rows), responses and shared setup (SI)."""

    name: str
    design: Design
    responses: tuple[str, ...]
    setup: Mapping[str, Any]  # scenario, duration, method, rtol, rate, signals, parameters (SI), options (SI)
    seed: int = 0
    source: Path | None = None
    spec: Mapping[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()  # the leakage conversions to echo (one line each)

    @property
    def factors(self) -> tuple[Factor, ...]:
        return self.design.factors

    def task_setup(self) -> dict[str, Any]:
        """What every point's task receives besides its factor values (JSON)."""
        return {**self.setup, "responses": list(self.responses),
                "factors": [{"name": f.name, "kind": f.kind, "target": f.target, "meaning": f.meaning,
                             **({"reference_pressure": f.reference_pressure}
                                if f.reference_pressure is not None else {})}
                            for f in self.factors]}

    def points(self) -> list[dict[str, Any]]:
        """The sweep-engine points: {"setup": ..., "x": {factor: SI value}} per design row."""
        setup = self.task_setup()
        return [{"setup": setup, "x": x} for x in self.design.points_si()]

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "seed": self.seed, "responses": list(self.responses), "setup": dict(self.setup),
                "design": {"type": self.design.kind, "points": len(self.design), **self.design.options},
                "factors": [f.describe() for f in self.factors]}


def _first_error(err: ValidationError) -> str:
    e = err.errors()[0]
    loc = ""
    for part in e["loc"]:
        loc += f"[{part}]" if isinstance(part, int) else (f".{part}" if loc else str(part))
    msg = "unknown key" if e["type"] == "extra_forbidden" else e["msg"]
    return f"key {loc}: {msg}" if loc else msg


def make_sweep(
    design: Design,
    responses: Sequence[str],
    *,
    name: str = "sweep",
    scenario: str = "leak-check",
    duration_s: float | None = None,
    method: str = "ida",
    rtol: float = 1e-6,
    rate_hz: float = 1000.0,
    signals: Sequence[str] = (),
    parameters: Mapping[str, str | float] | None = None,
    options: Mapping[str, str | float] | None = None,
    seed: int = 0,
) -> Sweep:
    """A checked `Sweep` from Python (the TOML file's keys as arguments; values with units as text)."""
    from workbench.doe.responses import resolve_response, scenario_names
    from workbench.model.parameters import ParameterSet, parse_quantity
    from workbench.simulation.simulate import METHODS

    for r in responses:
        resolve_response(r)
    if len(set(responses)) != len(responses):
        raise BadInputError("responses", "a response is named twice")
    if scenario not in scenario_names():
        raise BadInputError("setup.scenario", f"unknown scenario {scenario!r} (use {', '.join(scenario_names())})")
    if method not in METHODS:
        raise BadInputError("setup.method", f"unknown method {method!r} (use {', '.join(METHODS)})")
    nominal = ParameterSet.nominal()
    params_si: dict[str, float] = {}
    leak_texts: dict[str, str | float] = {}
    for pname, text in (parameters or {}).items():
        spec = nominal.spec(pname) if pname in nominal else None
        if spec is None:
            raise BadInputError(f"setup.parameters.{pname}", "unknown parameter")
        if pname == "h_leak" or pname.endswith("_h_leak"):
            leak_texts[pname] = text  # after the others: converted with them
            continue
        params_si[pname] = parse_quantity(text, spec.unit, f"setup.parameters.{pname}")
    notes: list[str] = []
    try:
        base = nominal.replace(params_si)
    except BadInputError as err:
        raise BadInputError(f"setup.parameters.{err.where}", err.what) from None
    for pname, text in leak_texts.items():
        # the one leakage vocabulary: a seal gap, or a flow at 270 bar or a stated pressure, converted at 40 degC
        # with the setup's other parameters (workbench.model.leakage.parse_leakage)
        from workbench.model.leakage import parse_leakage

        level = parse_leakage(text, base, where=f"setup.parameters.{pname}")
        params_si[pname] = level.gap
        if level.given == "flow":
            notes.append(f"setup.parameters.{pname}: {level.describe()}")
    try:
        nominal.replace(params_si)
    except BadInputError as err:
        raise BadInputError(f"setup.parameters.{err.where}", err.what) from None
    notes += [note for f in design.factors if (note := f.leakage_note())]
    opts: dict[str, float] = {}
    for key, text in (options or {}).items():
        if key not in _OPTION_UNITS:
            raise BadInputError(f"setup.options.{key}", f"unknown option (use {', '.join(_OPTION_UNITS)})")
        from bench_data.units import parse_quantity as parse_unit

        value = parse_unit(str(text), _OPTION_UNITS[key], f"setup.options.{key}")
        if not value > 0:
            raise BadInputError(f"setup.options.{key}", "must be positive")
        opts[key] = value
    if signals:
        from workbench.doe.responses import _model

        known = set(_model().output_names)
        for s in signals:
            if s not in known:
                raise BadInputError(f"setup.signals.{s}", "not an output of the model")
    setup = {"scenario": scenario, "duration": duration_s, "method": method, "rtol": rtol, "rate": rate_hz,
             "signals": list(signals), "parameters": params_si, "options": opts}
    return Sweep(name, design, tuple(responses), setup, seed, notes=tuple(notes))


def build_design(factors: Sequence[Factor], spec: DesignSpec, seed: int) -> Design:
    """The design a `[design]` table describes (space-filling designs drawn from `default_rng(seed)`)."""
    from workbench.doe import designs

    rng = np.random.default_rng(seed)
    kind = spec.type
    if kind in ("lhs", "sobol", "halton", "saltelli") and spec.n is None:
        raise BadInputError("design.n", f"a {kind} design needs n (the number of points)")
    if kind == "full-factorial":
        return designs.full_factorial(factors)
    if kind == "fractional-factorial":
        if not spec.generator:
            raise BadInputError("design.generator", "a fractional-factorial design needs a generator")
        return designs.fractional_factorial(factors, spec.generator)
    if kind == "ccd":
        if len(spec.center) != 2:
            raise BadInputError("design.center", "a ccd takes two centre counts [factorial, axial]")
        return designs.central_composite(factors, center=tuple(spec.center), alpha=spec.alpha, face=spec.face)
    if kind == "box-behnken":
        return designs.box_behnken(factors, center=spec.center[0])
    if kind == "plackett-burman":
        return designs.plackett_burman(factors)
    if kind == "lhs":
        return designs.latin_hypercube(factors, spec.n, rng, None if spec.optimization == "none"
                                       else spec.optimization)
    if kind == "sobol":
        return designs.sobol_sequence(factors, spec.n, rng)
    if kind == "halton":
        return designs.halton_sequence(factors, spec.n, rng)
    if kind == "saltelli":
        return designs.saltelli(factors, spec.n, rng)
    return designs.explicit_points(factors, spec.rows)


def sweep_from_dict(data: Mapping[str, Any], source: Path | None = None) -> Sweep:
    """A `Sweep` from the parsed TOML (see the module docstring); BadInputError names the key."""
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as err:
        raise BadInputError("sweep", _first_error(err)) from None
    factors = []
    for i, fs in enumerate(spec.factor):
        factors.append(make_factor(fs.name, unit=fs.unit, levels=fs.levels, low=fs.low, high=fs.high,
                                   target=fs.target, kind=fs.kind, where=f"factor[{i}] {fs.name}"))
    design = build_design(factors, spec.design, spec.seed)
    s = spec.setup
    sweep = make_sweep(design, spec.responses, name=spec.name, scenario=s.scenario,
                       duration_s=s.duration_s, method=s.method, rtol=s.rtol, rate_hz=s.rate_hz,
                       signals=s.signals, parameters=s.parameters, options=s.options, seed=spec.seed)
    return Sweep(sweep.name, sweep.design, sweep.responses, sweep.setup, sweep.seed, source, spec.model_dump(),
                 sweep.notes)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file. Any problem -> one-line `BadInputError` naming the file and the key."""
    path = Path(path)
    data = read_toml(path, what="sweep")
    try:
        return sweep_from_dict(data, path)
    except BadInputError as err:
        raise BadInputError(str(path), err.what if err.where == "sweep" else str(err)) from None
