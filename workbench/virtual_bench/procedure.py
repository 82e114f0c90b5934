"""The test procedure of the seed's section 3.2, as it runs on the virtual bench.

One test (a run) goes through, in order:

1. **Pressurisation with a slow ramp**: the reducer is opened slowly (`PressureReducer.pressurisation_time`)
   while the load actuator brings its force on and a slow position ramp is commanded (extension, against the
   load);
2. **Steady slow ramp**: the ramp goes on at the same speed at full pressure for `steady_time`, long enough for
   the slow flowmeter to settle. The steady leakage is extrapolated from the flowmeter (known time constant) over
   `leakage_window`, together with the chamber pressure drop;
3. **Back to mechanical zero** (ramp, then a short hold);
4. **The repeating on-ground sequence** of sinusoids, steps and ramps (the `bench-sequence` block of
   `workbench.simulation.scenarios`) until the end of the run.

For an injected-leakage run the restrictor is set the way the technician does it: with a trial opening, read the
steady flow on the flowmeter during phase 2, correct the opening (orifice flow is proportional to its area at a
given pressure drop), and repeat until the flowmeter reads the target (`_run_with_restrictor`).

All values SI. A run's stimulus, settings and phase times go into its `RunMetadata`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from bench_data.errors import BadInputError
from bench_data.run import BenchRun, RunMetadata
from bench_data.units import LEAK_REFERENCE_DELTA_P
from workbench.virtual_bench.acquisition import AcquisitionConfig, SensorErrors, acquire, draw_sensor_errors
from workbench.virtual_bench.rig import LPM, Bench, first_order_lag

#: Pressure drop at which the seed quotes the detected leakage (3.03 L/min at 270 bar), Pa.
REFERENCE_DELTA_P = LEAK_REFERENCE_DELTA_P


class UnitSimulator(Protocol):
    """The unit under test as the bench sees it (implemented over the EHSA model in `simulator.py`)."""

    half_stroke: float  # m, mechanical zero at mid-stroke
    piston_area_1: float  # m^2, extension side
    piston_area_2: float  # m^2, retraction side

    def simulate(self, time: np.ndarray, inputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Outputs (bench channel names plus internal signals, SI) on the uniform grid `time`."""
        ...


@dataclass(frozen=True)
class ProcedureConfig:
    """Timing and amplitudes of the section-3.2 procedure (plausible values; the seed gives no numbers)."""

    slow_ramp_amplitude: float = 0.3  # of the half-stroke, reached at the end of the steady slow ramp
    steady_time: float = 3.0  # s at full pressure: 3 flowmeter time constants, the rest is extrapolated
    settle_time: float = 1.0  # s at the start of the steady phase left out (pressure transients)
    return_time: float = 1.0  # s, ramp back to mechanical zero
    hold_time: float = 0.5  # s at zero before the sequence
    restrictor_iterations: int = 3  # full-run attempts at most after the pilot
    restrictor_tolerance: float = 0.2  # stop adjusting within this fraction of the flowmeter's stated accuracy
    #: the test sequence after the lead-in (`workbench.simulation.scenarios.Segment`s, SI), repeated to the end
    #: of the run; empty: the seed's on-ground `bench-sequence` block (a designed one: `workbench design-test`)
    sequence: tuple = ()

    def replace(self, **changes: Any) -> ProcedureConfig:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class RunSettings:
    """What the technician sets for one test."""

    test_id: str
    supply_fraction: float  # of nominal supply
    load_fraction: float  # of the unit's stall load
    leakage: float  # m^3/s the flowmeter must read in the steady slow ramp (0: restrictor closed)
    duration: float  # s


@dataclass(frozen=True)
class Schedule:
    """Phase times of one run, s from the start."""

    pressurised: float  # end of phase 1
    steady_end: float  # end of phase 2
    at_zero: float  # end of the ramp back to zero
    sequence_start: float  # start of the repeating sequence
    leakage_window: tuple[float, float]

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def schedule(bench: Bench, procedure: ProcedureConfig) -> Schedule:
    """Phase times from the bench's pressurisation time and the procedure."""
    t1 = bench.reducer.pressurisation_time
    t2 = t1 + procedure.steady_time
    t3 = t2 + procedure.return_time
    return Schedule(t1, t2, t3, t3 + procedure.hold_time, (t1 + procedure.settle_time, t2))


def stall_load(unit: UnitSimulator, bench: Bench) -> float:
    """The unit's stall load, N: extension against the load at nominal supply, rod side at tank pressure."""
    return unit.piston_area_1 * bench.reducer.nominal_supply - unit.piston_area_2 * bench.reducer.tank_pressure


def position_command(t: np.ndarray, unit: UnitSimulator, bench: Bench, procedure: ProcedureConfig) -> np.ndarray:
    """The position command of the whole run on the grid `t` (m): phases 1-3, then the on-ground sequence."""
    from workbench.simulation.scenarios import Scenario, Segment

    sch = schedule(bench, procedure)
    lead = [
        Segment("ramp", sch.steady_end, amplitude=procedure.slow_ramp_amplitude * unit.half_stroke),
        Segment("ramp", sch.at_zero - sch.steady_end, amplitude=0.0),
        Segment("hold", sch.sequence_start - sch.at_zero),
    ]
    duration = max(float(t[-1]), 1e-3)
    rest = max(duration - sch.sequence_start, 0.0)
    if procedure.sequence:
        own = list(procedure.sequence)
        block = own * max(1, math.ceil(rest / max(sum(s.duration for s in own), 1e-9)))
    else:
        block = sequence_block(rest, unit.half_stroke)
    signals = Scenario("section-3.2 procedure", tuple(lead + block)).with_duration(duration).inputs()
    return np.interp(t, signals.time, signals.values["position_command"])


def sequence_block(duration: float, half_stroke: float) -> list:
    """The repeating on-ground sequence of the `bench-sequence` scenario (its segments from the first sinusoid
    on), at least `duration` s of it."""
    from workbench.simulation.scenarios import builtin_scenario

    segs = builtin_scenario("bench-sequence", duration + 60.0, half_stroke=half_stroke).segments
    first = next(i for i, s in enumerate(segs) if s.kind == "sine")
    return list(segs[first:])


@dataclass(frozen=True)
class BenchConditions:
    """The drawn conditions of one run: reducer set point, oil temperature, restrictor opening."""

    supply_set_point: float  # Pa
    oil_start: float  # K
    oil_drift: float  # K/s
    restrictor_area: float = 0.0  # m^2


def draw_conditions(settings: RunSettings, bench: Bench, rng: np.random.Generator) -> BenchConditions:
    set_point = bench.reducer.set_point(settings.supply_fraction, rng)
    start, drift = bench.oil.draw(rng)
    return BenchConditions(set_point, start, drift)


def bench_inputs(
    t: np.ndarray, command: np.ndarray, unit: UnitSimulator, settings: RunSettings, bench: Bench,
    conditions: BenchConditions,
) -> dict[str, np.ndarray]:
    """The EHSA model's inputs on the grid `t`: command, supply, return, load, oil temperature, restrictor."""
    engage = bench.reducer.engage(t)
    load = bench.load_actuator.force(t, settings.load_fraction * stall_load(unit, bench), command, engage)
    # Flow drawn from the reducer, estimated from the commanded speed (for its droop).
    dt = float(t[1] - t[0])
    rod = first_order_lag(command, dt, 1.0 / (2 * np.pi * bench.load_actuator.position_loop_bandwidth))
    demand = unit.piston_area_1 * np.abs(np.gradient(rod, dt))
    return {
        "position_command": command,
        "supply_pressure": bench.reducer.supply(t, conditions.supply_set_point, demand),
        "return_pressure": bench.reducer.return_pressure(t),
        "load_force": load,
        "oil_temperature": bench.oil.profile(t, conditions.oil_start, conditions.oil_drift),
        "restrictor_area": np.full(t.shape, conditions.restrictor_area),
    }


def steady_flow(t: np.ndarray, reading: np.ndarray, window: tuple[float, float], time_constant: float) -> float:
    """Steady flow extrapolated from a first-order flowmeter's reading over `window`.

    Fits `reading = q_inf + c exp(-(t - t0) / time_constant)` by linear least squares (the meter's time constant
    is known from its data sheet), as the seed's technician "extrapolates a steady-state estimate".

    The two-parameter fit is solved in closed form with exactly rounded sums (`math.fsum`) and `math.exp`, not by
    `numpy.linalg.lstsq`: LAPACK's result depended on the BLAS kernel OpenBLAS picks for the CPU (measured here:
    OPENBLAS_CORETYPE=Haswell and =Prescott gave different bits), and numpy's vectorised `exp` on the CPU's SIMD
    extensions, so this way every machine gets the same number.
    """
    inside = (t >= window[0]) & (t <= window[1])
    if np.count_nonzero(inside) < 3:
        raise BadInputError("procedure.leakage_window", "holds fewer than three samples")
    tw = [float(v) for v in t[inside]]
    r = [float(v) for v in reading[inside]]
    e = [math.exp(-(v - tw[0]) / time_constant) for v in tw]
    n = len(e)
    e_mean, r_mean = math.fsum(e) / n, math.fsum(r) / n
    de = [v - e_mean for v in e]
    see = math.fsum(d * d for d in de)
    if see == 0.0:  # a constant basis (an infinite time constant): the mean is the steady value
        return r_mean
    c = math.fsum(d * (v - r_mean) for d, v in zip(de, r, strict=True)) / see
    return r_mean - c * e_mean


def window_mean(t: np.ndarray, x: np.ndarray, window: tuple[float, float]) -> float:
    inside = (t >= window[0]) & (t <= window[1])
    return float(np.mean(x[inside]))


def restrictor_guess(target: float, unit: UnitSimulator, settings: RunSettings, bench: Bench) -> float:
    """First trial opening (m^2): a sharp-edged orifice (Cd 0.61, oil 850 kg/m^3) at the load's pressure drop."""
    delta_p = max(settings.load_fraction * stall_load(unit, bench) / unit.piston_area_1, 20e5)
    return target / (0.61 * np.sqrt(2.0 * delta_p / 850.0))


def simulate_test(
    unit: UnitSimulator, t: np.ndarray, settings: RunSettings, bench: Bench, procedure: ProcedureConfig,
    conditions: BenchConditions, flowmeter_gain: float, rng: np.random.Generator,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The unit on the bench over the grid `t`: model outputs and the flowmeter's reading (m^3/s)."""
    command = position_command(t, unit, bench, procedure)
    out = unit.simulate(t, bench_inputs(t, command, unit, settings, bench, conditions))
    return out, bench.flowmeter.measure(t, out["bypass_flow"], flowmeter_gain, rng)


def adjust_restrictor(area: float, reading: float, settings: RunSettings, bench: Bench,
                      procedure: ProcedureConfig) -> tuple[bool, float]:
    """The technician's step: (reading within tolerance?, corrected opening). At a given pressure drop an
    orifice's flow is proportional to its area, so the opening is scaled by target / reading."""
    tolerance = procedure.restrictor_tolerance * bench.flowmeter.accuracy(settings.leakage)
    if abs(reading - settings.leakage) <= tolerance:
        return True, area
    if reading <= 0.0:
        raise BadInputError("leakage", f"no flow through the restrictor in {settings.test_id}: the chambers show "
                                       "no pressure drop in the slow ramp (a leakage run needs a load)")
    return False, area * settings.leakage / reading


def leakage_at_reference(flow: float, delta_p: float) -> float:
    """A turbulent orifice's flow scaled to the seed's 270 bar pressure drop, m^3/s."""
    return float(flow * np.sqrt(REFERENCE_DELTA_P / delta_p)) if delta_p > 0 else float("nan")


def describe_stimulus(unit: UnitSimulator, procedure: ProcedureConfig, sch: Schedule) -> str:
    if procedure.sequence:
        return (f"section-3.2 lead-in (slow ramp to {procedure.slow_ramp_amplitude:.0%} of half-stroke, back to "
                f"zero, hold), then the configured sequence of {len(procedure.sequence)} segments "
                f"({sum(s.duration for s in procedure.sequence):g} s, repeated) from {sch.sequence_start:g} s; "
                f"half-stroke {unit.half_stroke * 1e3:g} mm")
    return (f"section-3.2 procedure: pressurisation with slow ramp to {procedure.slow_ramp_amplitude:.0%} of half-"
            f"stroke ({sch.steady_end:g} s), back to zero, hold, then the repeating bench-sequence block from "
            f"{sch.sequence_start:g} s; half-stroke {unit.half_stroke * 1e3:g} mm")


def lpm(flow: float) -> float:
    """m^3/s -> L/min, for labels."""
    return flow / LPM


@dataclass(frozen=True)
class BenchState:
    """What is fixed for a whole campaign on one bench: the installed instruments' calibration errors."""

    sensors: SensorErrors
    flowmeter_gain: float

    def to_dict(self) -> dict[str, Any]:
        return {"sensors": self.sensors.to_dict(), "flowmeter_gain_error": self.flowmeter_gain}


def draw_bench_state(acquisition: AcquisitionConfig, bench: Bench, rng: np.random.Generator) -> BenchState:
    return BenchState(draw_sensor_errors(acquisition, rng), bench.flowmeter.draw_gain_error(rng))


@dataclass(frozen=True)
class RunResult:
    """One generated run and what the bench knows about it beyond the run itself (for the campaign manifest)."""

    run: BenchRun
    conditions: BenchConditions
    restrictor_log: tuple[dict[str, float], ...]
    restrictor_flow: float  # m^3/s, true mean flow through the restrictor over the leakage window


def run_test(
    unit: UnitSimulator, settings: RunSettings, bench: Bench, acquisition: AcquisitionConfig,
    procedure: ProcedureConfig, state: BenchState, rng: np.random.Generator, metadata: Mapping[str, Any],
) -> RunResult:
    """Run one test of the procedure on the virtual bench and acquire it as a `BenchRun`.

    `rng` is this run's own generator (its draws do not depend on other runs); `metadata` holds the campaign's
    `RunMetadata` fields (serial number, part number, ...) and `extra` items to add.
    """
    sch = schedule(bench, procedure)
    if settings.duration < sch.sequence_start:
        raise BadInputError("duration", f"{settings.duration:g} s is shorter than the procedure's lead-in "
                                          f"({sch.sequence_start:g} s: pressurisation, slow ramp, back to zero)")
    r_conditions, r_pilot, r_flow, r_acq = rng.spawn(4)
    conditions = draw_conditions(settings, bench, r_conditions)
    n = int(round(settings.duration * acquisition.sample_rate))
    t = np.arange(n * acquisition.oversampling) / acquisition.simulation_rate
    out, shown, log = _run_with_restrictor(unit, t, settings, bench, procedure, conditions, state, r_pilot, r_flow)
    if log:
        conditions = dataclasses.replace(conditions, restrictor_area=log[-1]["restrictor_area"])
    fine = {name: (t if name == "time" else out[name]) for name in acquisition.channels if name in out
            or name == "time"}
    if "bypass_flow" in fine:
        fine["bypass_flow"] = shown
    channels = acquire(fine, acquisition, state.sensors, r_acq)
    meta = run_metadata(unit, settings, bench, acquisition, procedure, sch, conditions, channels, out, t, metadata)
    true_flow = window_mean(t, out["bypass_flow"], sch.leakage_window) if "bypass_flow" in out else float("nan")
    return RunResult(BenchRun(channels, meta), conditions, tuple(log), true_flow)


def _run_with_restrictor(
    unit: UnitSimulator, t: np.ndarray, settings: RunSettings, bench: Bench, procedure: ProcedureConfig,
    conditions: BenchConditions, state: BenchState, r_pilot: np.random.Generator, r_flow: np.random.Generator,
) -> tuple[dict[str, np.ndarray], np.ndarray, list[dict[str, float]]]:
    """Simulate the run; for a leakage run, set the restrictor first the way the technician does.

    A pilot over phases 1-2 with a trial opening gives the first correction; then the whole run is simulated
    and, while its steady flowmeter reading is off the target by more than the tolerance, the opening is
    corrected and the run repeated (`restrictor_iterations` at most). Returns outputs, the flowmeter reading and
    the log of openings tried (empty without leakage).
    """
    attempts = r_flow.spawn(max(procedure.restrictor_iterations, 1))
    if settings.leakage <= 0:
        out, shown = simulate_test(unit, t, settings, bench, procedure, conditions, state.flowmeter_gain,
                                   attempts[0])
        return out, shown, []
    sch = schedule(bench, procedure)
    area = restrictor_guess(settings.leakage, unit, settings, bench)
    pilot = t[t <= sch.steady_end + 1e-9]
    log = []
    for k, rng in enumerate([r_pilot, *attempts]):
        grid = pilot if k == 0 else t
        cond = dataclasses.replace(conditions, restrictor_area=float(area))
        out, shown = simulate_test(unit, grid, settings, bench, procedure, cond, state.flowmeter_gain, rng)
        reading = steady_flow(grid, shown, sch.leakage_window, bench.flowmeter.time_constant)
        log.append({"restrictor_area": float(area), "flowmeter_reading": reading, "pilot": k == 0,
                    "delta_p": window_mean(grid, out["delta_p"], sch.leakage_window)})
        done, area = adjust_restrictor(area, reading, settings, bench, procedure)
        if done and k > 0:
            break
    return out, shown, log


def run_metadata(
    unit: UnitSimulator, settings: RunSettings, bench: Bench, acquisition: AcquisitionConfig,
    procedure: ProcedureConfig, sch: Schedule, conditions: BenchConditions, channels: Mapping[str, np.ndarray],
    out: Mapping[str, np.ndarray], t_fine: np.ndarray, metadata: Mapping[str, Any],
) -> RunMetadata:
    """The run's metadata: settings, stimulus, phase times, what the flowmeter read, the acquisition."""
    t = channels["time"]
    extra: dict[str, Any] = {
        "virtual_bench": True,
        "stroke": 2.0 * unit.half_stroke,
        "stall_load": stall_load(unit, bench),
        "load_force_target": settings.load_fraction * stall_load(unit, bench),
        "phase_pressurised": sch.pressurised,
        "phase_steady_end": sch.steady_end,
        "phase_at_zero": sch.at_zero,
        "phase_sequence_start": sch.sequence_start,
        "leakage_window_start": sch.leakage_window[0],
        "leakage_window_end": sch.leakage_window[1],
        "anti_alias_order": acquisition.anti_alias_order,
        "anti_alias_cutoff": acquisition.anti_alias_cutoff * acquisition.sample_rate,
        "flowmeter_time_constant": bench.flowmeter.time_constant,
        "flowmeter_accuracy_of_reading": bench.flowmeter.accuracy_of_reading,
        "flowmeter_accuracy_floor": bench.flowmeter.accuracy_floor,
        "load_actuator_bandwidth": bench.load_actuator.bandwidth,
    }
    for name in channels:  # the sensors' data-sheet figures, e.g. to weight residuals in a calibration
        spec = acquisition.sensors.get(name)
        if spec is not None:
            extra[f"noise_{name}"] = spec.noise
            extra[f"adc_lsb_{name}"] = spec.lsb
    if "bypass_flow" in channels and "delta_p" in channels:
        flow = steady_flow(t, channels["bypass_flow"], sch.leakage_window, bench.flowmeter.time_constant)
        delta_p = window_mean(t, channels["delta_p"], sch.leakage_window)
        extra.update(leakage_flowmeter_steady=flow, leakage_delta_p_steady=delta_p,
                     leakage_at_270bar=leakage_at_reference(flow, delta_p) if settings.leakage > 0 else 0.0)
    extra.update(metadata.get("extra", {}))
    oil = channels.get("oil_temperature")
    fields = {k: v for k, v in metadata.items() if k != "extra"}
    return RunMetadata(
        test_id=settings.test_id,
        nominal_supply_pressure=bench.reducer.nominal_supply,
        supply_fraction=settings.supply_fraction,
        load_fraction=settings.load_fraction,
        leakage_setting=settings.leakage,
        oil_temperature=float(np.mean(oil)) if oil is not None else float(np.mean(
            bench.oil.profile(t_fine, conditions.oil_start, conditions.oil_drift))),
        sample_rate=acquisition.sample_rate,
        stimulus=describe_stimulus(unit, procedure, sch),
        extra=extra,
        **fields,
    )
