"""The bench around the unit under test (seed, section 3.2): everything that is not the EHSA.

- `LoadActuator`: the second, force-controlled hydraulic actuator imposing 0/30/60 % of the unit's stall load. Its
  force loop has a finite bandwidth and does not fully reject the motion of the rod it pushes on (a velocity
  feed-through). The load force is an *input* of the EHSA model, so the rod velocity the load actuator sees is
  estimated from the position command through the position loop's bandwidth (documented approximation: the
  bench is simulated open-loop around the unit). Stated tolerance, measured on the reference campaign: the
  force holds its target within 0.1 % of stall in the steady slow ramp (Z v at 2.4 mm/s) and deviates by up to
  13 % of stall for a few milliseconds at the sequence's position steps.
- `PressureReducer`: supply through a manually set reducer at 85-100 % of nominal, opened slowly at the start of
  a test, with a setting error and a droop with the flow drawn; return at tank pressure.
- `OilTemperature`: measured, not controlled; it drifts linearly over a test from a start value that depends on
  how long the bench has been running.
- `DigitalFlowmeter`: the flowmeter on the by-pass restrictor path, a first-order lag of a time constant of
  seconds with a low update rate and a digital resolution.

Every number is SI; defaults are plausible values for a production EHSA bench (the seed gives no numbers), with
their source next to them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from bench_data.units import BAR, LPM


def first_order_lag(u: np.ndarray, dt: float, time_constant: float, y0: float | None = None) -> np.ndarray:
    """Response of `1 / (time_constant s + 1)` to `u` sampled every `dt` (zero-order-hold exact), from `y0`.

    `y0` defaults to `u[0]` (started in steady state).
    """
    u = np.asarray(u, dtype=np.float64)
    if time_constant <= 0.0:
        return u.copy()
    a = np.exp(-dt / time_constant)
    start = u[0] if y0 is None else y0
    # y[n] = a y[n-1] + (1 - a) u[n-1], written as a filter with its state set to reproduce y[0] = start.
    y, _ = signal.lfilter([0.0, 1.0 - a], [1.0, -a], u, zi=[start])
    return y


@dataclass(frozen=True)
class LoadActuator:
    """Force-controlled load actuator: `F = (F_cmd - Z v) / (tau s + 1)`, tau = 1 / (2 pi bandwidth)."""

    bandwidth: float = 20.0  # Hz, -3 dB of the force loop (plausible for a bench load actuator, 10-30 Hz)
    velocity_feedthrough: float = 5.0e4  # N/(m/s): residual force per rod speed the loop does not reject (plaus.)
    position_loop_bandwidth: float = 5.0  # Hz, EHSA position loop, to estimate rod speed from the command (plaus.)

    def force(self, t: np.ndarray, target: float, command: np.ndarray, engage: np.ndarray) -> np.ndarray:
        """Load force (N, positive resists extension) on the grid `t` for a target force held by the loop.

        `engage` (0..1) scales the force command while the bench is being pressurised.
        """
        dt = float(t[1] - t[0])
        rod = first_order_lag(command, dt, 1.0 / (2 * np.pi * self.position_loop_bandwidth))
        speed = np.gradient(rod, dt)
        demand = target * np.asarray(engage) - self.velocity_feedthrough * speed
        return first_order_lag(demand, dt, 1.0 / (2 * np.pi * self.bandwidth), y0=demand[0])


@dataclass(frozen=True)
class PressureReducer:
    """Supply pressure from a manually set reducer; return at tank pressure."""

    nominal_supply: float = 345e5  # Pa, 5000 psi (seed, section 2)
    tank_pressure: float = 3e5  # Pa abs, return/tank back pressure (same as workbench.simulation's default)
    pressurisation_time: float = 2.0  # s, slow opening of the reducer (seed: "slowly pressurized")
    # The run starts with the reducer cracked open to this fraction of nominal: the model starts from a steady
    # state, which needs some supply pressure (as workbench.simulation's bench-sequence, which starts at 10 %).
    initial_fraction: float = 0.1
    setting_error: float = 0.5 * BAR  # Pa, 1 sigma: set by hand against a gauge (plausible)
    droop: float = 0.2 * BAR / LPM  # Pa per m^3/s of flow drawn (0.2 bar per L/min; plausible reducer)
    time_constant: float = 0.02  # s, reducer response (plausible)

    def set_point(self, fraction: float, rng: np.random.Generator) -> float:
        """The pressure the technician actually sets for a `fraction` of nominal, Pa."""
        return fraction * self.nominal_supply + float(rng.normal(0.0, self.setting_error))

    def engage(self, t: np.ndarray) -> np.ndarray:
        """Opening of the reducer (0..1): a raised-cosine ramp over `pressurisation_time` from t = 0."""
        s = np.clip(np.asarray(t) / max(self.pressurisation_time, 1e-12), 0.0, 1.0)
        return 0.5 * (1.0 - np.cos(np.pi * s))

    def supply(self, t: np.ndarray, set_point: float, flow_demand: np.ndarray) -> np.ndarray:
        """Supply pressure (Pa abs) over the test: initial -> set point, less the droop with the flow drawn."""
        dt = float(t[1] - t[0])
        start = max(self.initial_fraction * self.nominal_supply, self.tank_pressure)
        target = start + (set_point - start) * self.engage(t)
        target = target - self.droop * np.abs(np.asarray(flow_demand))
        return first_order_lag(target, dt, self.time_constant)

    def return_pressure(self, t: np.ndarray) -> np.ndarray:
        return np.full(np.shape(t), self.tank_pressure)


@dataclass(frozen=True)
class OilTemperature:
    """Oil temperature over a test: monitored, not controlled (seed, section 3.2)."""

    start_mean: float = 313.15  # K, 40 degC at the start of a test (plausible bench oil temperature)
    start_spread: float = 3.0  # K, 1 sigma between tests (plausible)
    drift_low: float = 0.5 / 60.0  # K/s, 0.5 K/min: slowest warming over a test (plausible, throttling losses)
    drift_high: float = 2.0 / 60.0  # K/s, 2 K/min: fastest

    def draw(self, rng: np.random.Generator) -> tuple[float, float]:
        """(start temperature K, drift K/s) of one test."""
        return float(rng.normal(self.start_mean, self.start_spread)), float(rng.uniform(self.drift_low,
                                                                                           self.drift_high))

    def profile(self, t: np.ndarray, start: float, drift: float) -> np.ndarray:
        return start + drift * np.asarray(t, dtype=np.float64)


@dataclass(frozen=True)
class DigitalFlowmeter:
    """The digital flowmeter on the by-pass restrictor path (seed, section 3.2: much slower than the EHSA).

    Stated accuracy: +-(`accuracy_of_reading` * |reading| + `accuracy_floor`) in steady flow. The installed
    meter's gain error is drawn uniformly inside half the reading accuracy, so the steady reading stays inside
    the stated band with the noise and resolution added.
    """

    time_constant: float = 1.0  # s (plausible: a gear/turbine meter with display filtering, "of seconds")
    update_rate: float = 10.0  # Hz, digital output refresh (plausible)
    resolution: float = 0.01 * LPM  # m^3/s, 0.01 L/min display resolution (plausible)
    noise: float = 0.005 * LPM  # m^3/s, 1 sigma reading noise (plausible)
    accuracy_of_reading: float = 0.01  # 1 % of reading (plausible, turbine/gear meters 0.3-1 %)
    accuracy_floor: float = 0.02 * LPM  # m^3/s (plausible)

    def accuracy(self, flow: float) -> float:
        """Stated accuracy (m^3/s) of a steady reading of `flow`."""
        return self.accuracy_of_reading * abs(flow) + self.accuracy_floor

    def draw_gain_error(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(-0.5, 0.5) * self.accuracy_of_reading)

    def measure(self, t: np.ndarray, flow: np.ndarray, gain_error: float, rng: np.random.Generator) -> np.ndarray:
        """Reading (m^3/s) on the grid `t`: lag, gain error, noise, refreshed at `update_rate`, rounded."""
        t = np.asarray(t, dtype=np.float64)
        dt = float(t[1] - t[0])
        lagged = (1.0 + gain_error) * first_order_lag(flow, dt, self.time_constant)
        # The meter refreshes its output at update_rate: each sample shows the value of the last refresh.
        refresh = np.floor((t - t[0]) * self.update_rate + 1e-9).astype(np.int64)
        starts = np.searchsorted(refresh, np.arange(refresh[-1] + 1))
        shown = lagged[starts] + rng.normal(0.0, self.noise, size=starts.shape)
        shown = np.round(shown / self.resolution) * self.resolution
        return shown[refresh]


@dataclass(frozen=True)
class Bench:
    """The whole bench around the unit: load actuator, reducer, oil, flowmeter."""

    load_actuator: LoadActuator = LoadActuator()
    reducer: PressureReducer = PressureReducer()
    oil: OilTemperature = OilTemperature()
    flowmeter: DigitalFlowmeter = DigitalFlowmeter()
