"""Responses of a sweep point, and the sweep task that evaluates them on the real model.

Built-in responses (SI values):

- `f_HALeak` (m/Pa): the seed's internal-leakage feature (Table 1, section 4.1): RMS(spool position) /
  RMS(delta p), each over windows of `window_s` (1 s in the seed) in which the rod speed stays below
  `speed_threshold` (|x'| <= x'_thr), averaged over those windows; NaN when no window qualifies;
- `tracking_error` (m): RMS of rod position minus position command after `settle_s`;
- `settling_time` (s): from the command's step (the first sample 1 % of the way to its final value) until the rod
  stays within 2 % of the step of the final command; NaN without a step;
- `pressure_gain` (Pa/m): the system pressure gain Kp_system of `workbench.linear` (rod blocked, trimmed at the
  point's supply, load, leakage and temperature; no simulation);
- `leak_270bar` (m^3/s): the unit's internal leakage at 270 bar and 40 degC through the seal model (Eq. 5).

A user response is a picklable top-level function `fn(result, context) -> float` (or a mapping of floats),
given by `module:qualname`; `result` is the `SimulationResult` (None if no response needs a simulation) and
`context` a `PointContext` (model, parameter values, scenario, resolved conditions).

`evaluate_point(setup, x)` is the sweep task: `setup` the shared settings (scenario, method, responses, the
factors' meaning), `x` the point's factor values in SI.
"""

from __future__ import annotations

import functools
import importlib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench_data.errors import BadInputError

#: Built-in responses and whether they need a simulation.
BUILTIN = {"f_HALeak": True, "tracking_error": True, "settling_time": True, "pressure_gain": False,
           "leak_270bar": False}
#: Units of the built-in responses (SI).
UNITS = {"f_HALeak": "m/Pa", "tracking_error": "m", "settling_time": "s", "pressure_gain": "Pa/m",
         "leak_270bar": "m^3/s"}
#: The one table of the responses' display units: SI unit -> (engineering unit, factor from SI). f_HALeak in
#: µm/bar, the pressure gain in bar/mm, the leakage in L/min (at 270 bar for leak_270bar).
DISPLAY_UNITS = {"m/Pa": ("µm/bar", 1e6 * 1e5), "m": ("mm", 1e3), "Pa/m": ("bar/mm", 1e-5 * 1e-3),
                 "m^3/s": ("L/min", 6e4), "s": ("s", 1.0)}


def display_unit(si_unit: str) -> tuple[str, float]:
    """(engineering unit, factor from SI) a response in `si_unit` is shown in (DISPLAY_UNITS; others as is)."""
    return DISPLAY_UNITS.get(si_unit, (si_unit, 1.0))


#: Defaults of the response options (SI).
OPTIONS = {
    "window_s": 1.0,  # s: the seed's moving window (section 4.1)
    "speed_threshold": 2.0e-3,  # m/s: plausible estimate, above the 1.6 mm/s peak of the leak-check sine
    "settle_s": 1.0,  # s: windows start after the pressurisation transient
}
#: The DOE's own scenario: 1 s hold (settle), then a slow 1 mm, 0.25 Hz sine (peak speed 1.6 mm/s): the low-speed
#: condition in which the seed computes f_HALeak.
LEAK_CHECK = "leak-check"
LEAK_CHECK_DURATION = 5.0  # s


def scenario_names() -> tuple[str, ...]:
    from workbench.simulation.scenarios import BUILTIN_SCENARIOS

    return (LEAK_CHECK, *BUILTIN_SCENARIOS)


def resolve_response(name: str) -> tuple[str, Callable[..., Any] | None, bool]:
    """(name, callable or None for a built-in, needs a simulation). A user response is `module:qualname`."""
    if name in BUILTIN:
        return name, None, BUILTIN[name]
    if ":" not in name:
        raise BadInputError(f"response {name}", f"unknown response (built-ins: {', '.join(BUILTIN)}; or a "
                                                "function as module:qualname)")
    module, _, qual = name.partition(":")
    try:
        obj: Any = importlib.import_module(module)
        for part in qual.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as err:
        raise BadInputError(f"response {name}", f"cannot import it ({err})") from None
    if not callable(obj):
        raise BadInputError(f"response {name}", "is not callable")
    return qual.split(".")[-1], obj, True


@dataclass(frozen=True)
class PointContext:
    """What a response sees besides the simulation: model, parameter vector, scenario and conditions (SI)."""

    model: Any
    params: Any  # ParameterSet
    p: np.ndarray
    scenario: Any
    supply_pressure: float  # Pa, absolute, at the end of pressurisation
    return_pressure: float
    load_force: float  # N
    oil_temperature: float  # K
    options: Mapping[str, float]


# --- built-in responses ------------------------------------------------------------------------------------


def f_haleak(time: np.ndarray, spool: np.ndarray, delta_p: np.ndarray, speed: np.ndarray, *, window_s: float,
             speed_threshold: float, start: float = 0.0) -> float:
    """RMS(spool) / RMS(delta p) averaged over the `window_s` windows (from `start`) where |speed| stays
    below `speed_threshold`; NaN if none qualifies (seed Table 1, f_HALeak)."""
    t = np.asarray(time, float)
    ratios = []
    edges = np.arange(start, t[-1] + 1e-12, window_s)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        m = (t >= a) & (t < b)
        if m.sum() < 2 or np.max(np.abs(speed[m])) > speed_threshold:
            continue
        rms_dp = math.sqrt(float(np.mean(np.square(delta_p[m]))))
        if rms_dp > 0:
            ratios.append(math.sqrt(float(np.mean(np.square(spool[m])))) / rms_dp)
    return float(np.mean(ratios)) if ratios else float("nan")


def settling_time(time: np.ndarray, command: np.ndarray, output: np.ndarray, band: float = 0.02) -> float:
    """Seconds from the command's step to the last time the output is outside `band` x step of the final
    command (NaN when the command does not move)."""
    t, c, y = (np.asarray(a, float) for a in (time, command, output))
    step = c[-1] - c[0]
    if abs(step) <= 1e-12:
        return float("nan")
    k0 = int(np.argmax(np.abs(c - c[0]) > 0.01 * abs(step)))
    outside = np.nonzero(np.abs(y - c[-1]) > band * abs(step))[0]
    if outside.size == 0:
        return 0.0
    k = outside[-1]
    return float(t[min(k + 1, t.size - 1)] - t[k0])


def _builtin(name: str, result: Any, ctx: PointContext) -> float:
    o = ctx.options
    if name == "f_HALeak":
        return f_haleak(result.time, result["spool_position"], result["delta_p"], result["rod_velocity"],
                        window_s=o["window_s"], speed_threshold=o["speed_threshold"], start=o["settle_s"])
    if name == "tracking_error":
        keep = result.time >= o["settle_s"]
        err = result["rod_position"][keep] - result["position_command"][keep]
        return math.sqrt(float(np.mean(np.square(err))))
    if name == "settling_time":
        return settling_time(result.time, result["position_command"], result["rod_position"])
    if name == "pressure_gain":
        from workbench.linear.analysis import system_pressure_gain
        from workbench.linear.spec import OperatingPoint

        op = OperatingPoint(supply_pressure=ctx.supply_pressure, return_pressure=ctx.return_pressure,
                            load_force=ctx.load_force, oil_temperature=ctx.oil_temperature)
        return system_pressure_gain(ctx.model, ctx.params, op)
    if name == "leak_270bar":
        from workbench.linear.trim import leak_flow_at_reference

        return float(leak_flow_at_reference(ctx.model, ctx.p))
    raise KeyError(name)  # pragma: no cover - resolve_response refuses unknown names


# --- the sweep task ----------------------------------------------------------------------------------------


@functools.cache
def _model():
    from workbench.model.ehsa import default_model

    return default_model()


def base_scenario(name: str, duration: float | None, half_stroke: float):
    """A scenario by name (`scenario_names`), cut or extended to `duration` s."""
    from workbench.simulation.scenarios import Scenario, Segment, builtin_scenario

    if name == LEAK_CHECK:
        scen = Scenario(LEAK_CHECK, (Segment("hold", 1.0), Segment("sine", 4.0, amplitude=1e-3, frequency=0.25)),
                        description="1 s hold, then a 1 mm 0.25 Hz sine (low speed, for f_HALeak)")
        return scen.with_duration(duration) if duration else scen
    return builtin_scenario(name, duration, half_stroke=half_stroke)


def point_context(setup: Mapping[str, Any], x: Mapping[str, Any]) -> PointContext:
    """Apply the point's factors to the nominal unit (plus `setup["parameters"]`) and the scenario."""
    import dataclasses

    from workbench.linear import roles
    from workbench.linear.trim import stall_force
    from workbench.model.leakage import leakage_level
    from workbench.model.parameters import ParameterSet
    from workbench.simulation.inputs import DEFAULT_INPUTS
    from workbench.simulation.scenarios import half_stroke

    model = _model()
    meaning = {f["name"]: f for f in setup["factors"]}
    updates = dict(setup.get("parameters", {}))
    cond: dict[str, tuple[str, float]] = {}
    leak_dp = None  # Pa: a leakage flow factor's stated reference pressure (None: 270 bar)
    scen_name, duration = setup.get("scenario", LEAK_CHECK), setup.get("duration")
    for name, value in x.items():
        f = meaning[name]
        if f["kind"] in ("parameter", "fault"):
            updates[f["target"]] = float(value)
        elif f["kind"] == "condition":
            cond[f["target"]] = (f["meaning"], float(value))
            if f["target"] == "leakage":
                leak_dp = f.get("reference_pressure")
        elif f["target"] == "scenario":
            scen_name = str(value)
        else:
            duration = float(value)
    params = ParameterSet.nominal().replace(updates)
    scen = base_scenario(scen_name, duration, half_stroke(params))
    scale = 1.0
    if "supply" in cond:
        meaning_s, v = cond["supply"]
        scale = v if meaning_s == "fraction" else v / DEFAULT_INPUTS["supply_pressure"]
    segs = tuple(dataclasses.replace(s, supply_pressure=None if s.supply_pressure is None
                                     else s.supply_pressure * scale) for s in scen.segments)
    supply_end = max([s.supply_pressure for s in segs if s.supply_pressure] + [scen.supply_pressure * scale])
    p = roles.param_vector(model, params)
    if "leakage" in cond:
        kind, q = cond["leakage"]
        # The one leakage conversion (workbench.model.leakage, Eq. 5 with this point's parameters, at 40 degC);
        # a flow below what the tightest gap of the parameter table passes means that gap ("no leakage").
        level = leakage_level(kind, q, params, reference_pressure=leak_dp, where="factor leakage")
        gap = max(level.gap, params.spec("h_leak").lower)
        params = params.replace(h_leak=gap)
        p = roles.param_vector(model, params)
    load = scen.load_force
    if "load" in cond:
        kind, v = cond["load"]
        load = v * stall_force(model, p, supply_end, scen.return_pressure)[0 if v >= 0 else 1] \
            if kind == "fraction" else v
    temperature = cond["temperature"][1] if "temperature" in cond else scen.oil_temperature
    scen = dataclasses.replace(scen, segments=segs, supply_pressure=scen.supply_pressure * scale,
                               load_force=load, oil_temperature=temperature)
    options = {**OPTIONS, **setup.get("options", {})}
    return PointContext(model, params, p, scen, supply_end, scen.return_pressure, load, temperature, options)


def evaluate_point(setup: Mapping[str, Any], x: Mapping[str, Any]) -> dict[str, Any]:
    """The sweep task: the responses named in `setup["responses"]` at the point `x` (factor name -> SI value).

    Returns {response: float, ...} (a user response returning a mapping adds `name.key` entries), plus
    `_signals` ({"time": ..., name: ...}) when `setup["signals"]` names model outputs to keep.
    """
    from workbench.simulation.simulate import simulate

    ctx = point_context(setup, x)
    resolved = [resolve_response(r) for r in setup["responses"]]
    signals = list(setup.get("signals", []))
    result = None
    if signals or any(needs for _, _, needs in resolved):
        result = simulate(ctx.model, ctx.params, ctx.scenario, method=setup.get("method", "ida"),
                          rtol=float(setup.get("rtol", 1e-6)), rate=float(setup.get("rate", 1000.0)))
    out: dict[str, Any] = {}
    for name, fn, _ in resolved:
        if fn is None:
            out[name] = float(_builtin(name, result, ctx))
            continue
        value = fn(result, ctx)
        if isinstance(value, Mapping):
            out.update({f"{name}.{k}": float(v) for k, v in value.items()})
        else:
            out[name] = float(value)
    if signals:
        out["_signals"] = {"time": np.asarray(result.time), **{s: np.asarray(result[s]) for s in signals}}
    return out
