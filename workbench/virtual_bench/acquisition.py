"""The bench's acquisition chain: sensor calibration errors, sensor noise, anti-alias filter, sampling, ADC.

What a channel goes through, in the order the hardware applies it:

1. the sensor's calibration error: `measured = (1 + gain_error) * true + offset_error` (fixed for the bench, drawn
   once per campaign by `draw_sensor_errors`);
2. the sensor's broadband noise, added on the simulation grid and scaled so that its standard deviation *after*
   the anti-alias filter equals the stated `noise` (the acquired noise is therefore band-limited, as on a rig);
3. the analog anti-alias filter: a Butterworth low-pass of `anti_alias_order` at `anti_alias_cutoff * sample_rate`,
   discretised on the simulation grid (bilinear transform with pre-warping) and run causally from steady state;
4. sampling at `sample_rate` (the simulation grid is `oversampling` times finer; every `oversampling`-th point);
5. the ADC: `bits` over the sensor's full-scale range, rounding to the nearest code and clipping at the rails.

Acquired values are returned as float64 numbers that are exactly representable in float32, so a float32 store
round-trips them bit for bit. Digital channels (the position command, the time base) are sampled only.

Defaults are plausible values for a production EHSA test bench with 16-bit acquisition; each carries its source
in `SensorSpec.source`. All values SI.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import signal

from bench_data.errors import BadInputError
from bench_data.units import BAR

MM = 1e-3  # m
MA = 1e-3  # A
KN = 1e3  # N
ZERO_CELSIUS = 273.15  # K


@dataclass(frozen=True)
class SensorSpec:
    """One analog sensor and its ADC channel. SI units.

    `gain_error` and `offset_error` are the 1-sigma calibration errors of the installed sensor (relative, and in
    the channel's unit); `noise` is the standard deviation of the acquired noise.
    """

    low: float  # ADC full-scale range, lower end
    high: float  # upper end
    noise: float
    gain_error: float = 0.0
    offset_error: float = 0.0
    bits: int = 16
    source: str = ""

    @property
    def lsb(self) -> float:
        """Quantisation step of the ADC, in the channel's unit."""
        return (self.high - self.low) / (2**self.bits - 1)


def default_sensors() -> dict[str, SensorSpec]:
    """The bench's analog sensors (channel name -> spec), plausible values for a 345 bar EHSA production bench."""
    pressure = "0-500 bar abs transducer, 0.04 % FS noise; zeroed at tank pressure before each test (plausible)"
    lvdt = "LVDT with demodulator: 0.3 % gain, rigging offset (plausible, production-bench practice)"
    return {
        "rod_position": SensorSpec(-100 * MM, 100 * MM, 2e-6, gain_error=3e-3, offset_error=0.1 * MM,
                                   source=lvdt),
        "spool_position": SensorSpec(-1 * MM, 1 * MM, 0.2e-6, gain_error=5e-3, offset_error=2e-6,
                                     source=lvdt + "; spool null offset 2 um"),
        "mode_valve_position": SensorSpec(-10 * MM, 10 * MM, 2e-6, gain_error=5e-3, offset_error=10e-6,
                                          source=lvdt),
        "p1": SensorSpec(0.0, 500 * BAR, 0.2 * BAR, gain_error=1e-3, source=pressure),
        "p2": SensorSpec(0.0, 500 * BAR, 0.2 * BAR, gain_error=1e-3, source=pressure),
        "supply_pressure": SensorSpec(0.0, 500 * BAR, 0.2 * BAR, gain_error=1e-3, source=pressure),
        "delta_p": SensorSpec(-400 * BAR, 400 * BAR, 0.15 * BAR, gain_error=1e-3,
                              source="+-400 bar differential transducer, 0.02 % FS noise (plausible)"),
        "return_pressure": SensorSpec(0.0, 50 * BAR, 0.02 * BAR, gain_error=1e-3,
                                      source="0-50 bar abs transducer, 0.04 % FS noise (plausible)"),
        "coil_current_1": SensorSpec(-20 * MA, 20 * MA, 5e-6, gain_error=1e-3,
                                     source="shunt + isolation amplifier, 0.01 % FS noise (plausible)"),
        "coil_current_2": SensorSpec(-20 * MA, 20 * MA, 5e-6, gain_error=1e-3,
                                     source="shunt + isolation amplifier, 0.01 % FS noise (plausible)"),
        "load_force": SensorSpec(-300 * KN, 300 * KN, 30.0, gain_error=1e-3,
                                 source="strain-gauge load cell +-300 kN, class 0.1 (plausible)"),
        "oil_temperature": SensorSpec(ZERO_CELSIUS - 20.0, ZERO_CELSIUS + 150.0, 0.05,
                                      source="PT100 in the supply line, 0.05 K noise (plausible)"),
        "rod_lvdt_v1": SensorSpec(-10.0, 10.0, 1e-3, source="LVDT secondary voltage, +-10 V ADC (plausible)"),
        "rod_lvdt_v2": SensorSpec(-10.0, 10.0, 1e-3, source="LVDT secondary voltage, +-10 V ADC (plausible)"),
    }


#: The channels the seed's bench records (section 3.2): the EHSA's own signals (rod and spool LVDTs, chamber
#: pressures, control signals and coil currents), the plant's (supply, return, oil temperature), the load
#: actuator's force and the by-pass flowmeter. The LVDT secondary voltages and the mode-valve LVDT can be added.
BENCH_CHANNELS = (
    "time", "position_command", "rod_position", "spool_position", "p1", "p2", "delta_p", "supply_pressure",
    "return_pressure", "coil_current_1", "coil_current_2", "load_force", "oil_temperature", "bypass_flow",
)


@dataclass(frozen=True)
class AcquisitionConfig:
    """Sample rate, anti-alias filter and sensors of the bench's acquisition module.

    The simulation grid is `oversampling` times finer than the sample rate; the anti-alias filter runs on it.
    Defaults: 1 kHz, 4th-order Butterworth at fs/4 (24 dB down at Nyquist), 16-bit ADCs (plausible for a
    production test bench; the seed does not state its acquisition). Twice the sample rate is enough for that
    filter: what lies between the sample Nyquist and the grid's is attenuated by at least 24 dB before sampling,
    and the model has little above the grid's Nyquist (its fastest mode, the jet pipe, is at several hundred Hz).
    Each grid point costs the integrator a restart, so a finer grid is slower.
    """

    sample_rate: float = 1000.0  # Hz
    oversampling: int = 2
    anti_alias_order: int = 4
    anti_alias_cutoff: float = 0.25  # -3 dB frequency as a fraction of sample_rate
    sensors: Mapping[str, SensorSpec] = field(default_factory=default_sensors)
    channels: tuple[str, ...] = BENCH_CHANNELS  # recorded channels, in file order

    def __post_init__(self) -> None:
        if not (np.isfinite(self.sample_rate) and self.sample_rate > 0):
            raise BadInputError("acquisition.sample_rate", f"must be a positive rate in Hz, got {self.sample_rate}"
                                )
        if int(self.oversampling) != self.oversampling or self.oversampling < 1:
            raise BadInputError("acquisition.oversampling", f"must be a whole number >= 1, got {self.oversampling}"
                                )
        if not 0.0 < self.anti_alias_cutoff < 0.5:
            raise BadInputError("acquisition.anti_alias_cutoff", "must lie between 0 and 0.5 (Nyquist)")

    @property
    def simulation_rate(self) -> float:
        """Rate of the grid the rig is simulated on, Hz."""
        return self.sample_rate * self.oversampling

    def replace(self, **changes: Any) -> AcquisitionConfig:
        return dataclasses.replace(self, **changes)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description for run metadata and the campaign manifest."""
        return {
            "sample_rate": self.sample_rate,
            "channels": list(self.channels),
            "oversampling": self.oversampling,
            "anti_alias": {"type": "butterworth", "order": self.anti_alias_order,
                           "cutoff_hz": self.anti_alias_cutoff * self.sample_rate},
            "sensors": {name: dataclasses.asdict(spec) for name, spec in self.sensors.items()},
        }


@dataclass(frozen=True)
class SensorErrors:
    """The calibration errors of the installed sensors (channel -> relative gain error, offset in SI)."""

    gain: Mapping[str, float]
    offset: Mapping[str, float]

    def to_dict(self) -> dict[str, dict[str, float]]:
        return {"gain": dict(self.gain), "offset": dict(self.offset)}

    @staticmethod
    def none() -> SensorErrors:
        return SensorErrors({}, {})


def draw_sensor_errors(config: AcquisitionConfig, rng: np.random.Generator) -> SensorErrors:
    """Calibration errors of one bench's sensors, normal with each spec's sigma (sorted channel order)."""
    gain, offset = {}, {}
    for name in sorted(config.sensors):
        spec = config.sensors[name]
        gain[name] = float(rng.normal(0.0, spec.gain_error)) if spec.gain_error else 0.0
        offset[name] = float(rng.normal(0.0, spec.offset_error)) if spec.offset_error else 0.0
    return SensorErrors(gain, offset)


@functools.lru_cache(maxsize=32)
def anti_alias_filter(order: int, cutoff: float, sample_rate: float, simulation_rate: float) -> np.ndarray:
    """Second-order sections of the analog Butterworth anti-alias filter discretised at `simulation_rate`.

    `cutoff` is the -3 dB frequency as a fraction of `sample_rate`. Bilinear transform with pre-warping keeps the
    -3 dB point exact.
    """
    f_c = cutoff * sample_rate
    if f_c >= 0.5 * simulation_rate:
        raise BadInputError("acquisition.oversampling",
                            "the anti-alias cutoff must lie below the simulation grid's Nyquist frequency")
    return signal.butter(order, f_c, btype="low", output="sos", fs=simulation_rate)



@functools.lru_cache(maxsize=32)
def _noise_gain(order: int, cutoff: float, sample_rate: float, simulation_rate: float) -> float:
    sos = anti_alias_filter(order, cutoff, sample_rate, simulation_rate)
    impulse = np.zeros(1 << 15)
    impulse[0] = 1.0
    return float(np.sqrt(np.sum(signal.sosfilt(sos, impulse) ** 2)))


def noise_gain(config: AcquisitionConfig) -> float:
    """Standard deviation of the anti-alias filter's output for unit white noise at its input: sqrt(sum h^2)."""
    return _noise_gain(config.anti_alias_order, config.anti_alias_cutoff, config.sample_rate,
                       config.simulation_rate)


def lowpass(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Run the filter causally, started in steady state at the first sample (no start-up transient)."""
    zi = signal.sosfilt_zi(sos) * x[0]
    y, _ = signal.sosfilt(sos, x, zi=zi)
    return y


def quantise(x: np.ndarray, spec: SensorSpec) -> np.ndarray:
    """ADC conversion: nearest code over [low, high], clipped at the rails; float32-exact float64 values."""
    codes = np.clip(np.rint((x - spec.low) / spec.lsb), 0, 2**spec.bits - 1)
    return float32_exact(spec.low + codes * spec.lsb)


def float32_exact(x: np.ndarray) -> np.ndarray:
    """`x` rounded to the nearest float32, as float64 (so float32 storage round-trips it exactly)."""
    return np.asarray(x, dtype=np.float64).astype(np.float32).astype(np.float64)


def acquire_channel(
    x_fine: np.ndarray, spec: SensorSpec, config: AcquisitionConfig, gain: float, offset: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """One analog channel from the simulation grid to acquired samples (steps 1-5 of the module docstring)."""
    sos = anti_alias_filter(config.anti_alias_order, config.anti_alias_cutoff, config.sample_rate,
                            config.simulation_rate)
    measured = (1.0 + gain) * np.asarray(x_fine, dtype=np.float64) + offset
    if spec.noise > 0.0:
        measured = measured + rng.normal(0.0, spec.noise / noise_gain(config), size=measured.shape)
    filtered = lowpass(sos, measured)
    return quantise(filtered[:: config.oversampling], spec)


def acquire(
    fine: Mapping[str, np.ndarray], config: AcquisitionConfig, errors: SensorErrors, rng: np.random.Generator,
) -> dict[str, np.ndarray]:
    """All channels of one run from the simulation grid (`fine["time"]` at `config.simulation_rate`) to samples.

    Channels with a `SensorSpec` go through the analog chain; the others (digital ones) are only sampled. Noise is
    drawn channel by channel in the order of `fine`, so the same inputs and seed give the same numbers.
    """
    if "time" not in fine:
        raise BadInputError("acquisition", "the simulated signals have no 'time' channel")
    t = np.asarray(fine["time"], dtype=np.float64)
    if len(t) > 1 and not np.allclose(np.diff(t), 1.0 / config.simulation_rate, rtol=1e-6, atol=0.0):
        raise BadInputError("acquisition",
                            f"simulated signals must be on a uniform {config.simulation_rate:g} Hz grid")
    out: dict[str, np.ndarray] = {}
    for name, values in fine.items():
        spec = config.sensors.get(name)
        if spec is None:
            sampled = np.asarray(values, dtype=np.float64)[:: config.oversampling]
            out[name] = sampled if name == "time" else float32_exact(sampled)
        else:
            out[name] = acquire_channel(values, spec, config, errors.gain.get(name, 0.0),
                                        errors.offset.get(name, 0.0), rng)
    return out
