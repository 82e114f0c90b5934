"""The virtual bench's acquisition chain and bench components, on plain NumPy signals.

Each check is against a closed form: Butterworth -3 dB at the cutoff, the stated noise after the filter, ADC
codes and rails, first-order step responses, the flowmeter's update rate and resolution.
"""

from __future__ import annotations

import numpy as np
import pytest

from bench_data.errors import BadInputError
from workbench.virtual_bench.acquisition import (
    AcquisitionConfig,
    SensorErrors,
    SensorSpec,
    acquire,
    acquire_channel,
    draw_sensor_errors,
    quantise,
)
from workbench.virtual_bench.procedure import steady_flow
from workbench.virtual_bench.rig import LPM, DigitalFlowmeter, LoadActuator, PressureReducer, first_order_lag

FINE = AcquisitionConfig(sample_rate=500.0, oversampling=4)
QUIET = SensorSpec(-10.0, 10.0, 0.0, bits=24)  # no noise, 1.2 uV steps: only the filter acts


def fine_time(config: AcquisitionConfig, duration: float) -> np.ndarray:
    return np.arange(int(duration * config.simulation_rate)) / config.simulation_rate


def sine_gain(config: AcquisitionConfig, frequency: float) -> float:
    """Steady amplitude ratio of the acquired sine (least-squares fit over the last half of 4 s)."""
    t = fine_time(config, 4.0)
    y = acquire_channel(np.sin(2 * np.pi * frequency * t), QUIET, config, 0.0, 0.0, np.random.default_rng(0))
    ts = t[:: config.oversampling]
    keep = ts > 2.0
    basis = np.column_stack([np.sin(2 * np.pi * frequency * ts[keep]), np.cos(2 * np.pi * frequency * ts[keep])])
    coef, *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
    return float(np.hypot(*coef))


def test_anti_alias_filter_is_3db_down_at_its_cutoff_and_flat_well_below():
    f_c = FINE.anti_alias_cutoff * FINE.sample_rate
    assert sine_gain(FINE, f_c) == pytest.approx(1 / np.sqrt(2), rel=2e-3)
    # 4th-order Butterworth: |H| = 1 / sqrt(1 + (f/fc)^8), 1 - 5e-9 at fc/10
    assert sine_gain(FINE, f_c / 10) == pytest.approx(1.0, abs=1e-4)
    assert sine_gain(FINE, 0.8 * f_c) == pytest.approx(1 / np.sqrt(1 + 0.8**8), rel=3e-3)


def test_acquired_noise_has_the_stated_standard_deviation_after_the_filter():
    spec = SensorSpec(0.0, 500e5, 0.2e5)
    t = fine_time(FINE, 200.0)
    y = acquire_channel(np.full(t.shape, 200e5), spec, FINE, 0.0, 0.0, np.random.default_rng(1))
    # 100,000 samples, coloured by the filter (about 4 samples correlated): sampling error of the std < 1 %
    assert np.std(y) == pytest.approx(0.2e5, rel=0.02)
    assert np.mean(y) == pytest.approx(200e5, abs=3 * 0.2e5 / np.sqrt(len(y) / 4))


def test_adc_rounds_to_codes_clips_at_the_rails_and_is_float32_exact():
    spec = SensorSpec(-1.0, 1.0, 0.0, bits=8)
    x = np.linspace(-1.5, 1.5, 10_001)
    y = quantise(x, spec)
    codes = (y - spec.low) / spec.lsb
    np.testing.assert_allclose(codes, np.rint(codes), atol=1e-5)
    assert y.min() == pytest.approx(-1.0) and y.max() == pytest.approx(1.0, abs=1e-6)
    inside = np.abs(x) <= 1.0
    assert np.max(np.abs(y[inside] - x[inside])) <= spec.lsb / 2 + 1e-6
    np.testing.assert_array_equal(y.astype(np.float32).astype(np.float64), y)


def test_sensor_gain_and_offset_errors_map_the_true_value():
    t = fine_time(FINE, 1.0)
    spec = SensorSpec(-0.1, 0.1, 0.0, bits=24)
    y = acquire_channel(np.full(t.shape, 0.02), spec, FINE, 3e-3, 1e-4, np.random.default_rng(0))
    np.testing.assert_allclose(y, 1.003 * 0.02 + 1e-4, atol=spec.lsb)


def test_sensor_errors_are_drawn_with_the_stated_sigma():
    config = AcquisitionConfig()
    rng = np.random.default_rng(2)
    draws = [draw_sensor_errors(config, rng) for _ in range(2000)]
    gains = np.array([d.gain["rod_position"] for d in draws])
    offsets = np.array([d.offset["rod_position"] for d in draws])
    spec = config.sensors["rod_position"]
    # std of a normal sample of 2000: relative sampling error 1/sqrt(2 * 2000) = 1.6 %; 4 sigma bounds
    assert np.std(gains) == pytest.approx(spec.gain_error, rel=0.065)
    assert np.std(offsets) == pytest.approx(spec.offset_error, rel=0.065)
    assert abs(np.mean(gains)) < 4 * spec.gain_error / np.sqrt(2000)
    assert all(d.offset["p1"] == 0.0 for d in draws[:10])  # pressure transducers zeroed before each test


def test_acquire_samples_digital_channels_and_keeps_the_time_base():
    t = fine_time(FINE, 0.5)
    cmd = 0.01 * np.sin(2 * np.pi * t)
    out = acquire({"time": t, "position_command": cmd, "p1": np.full(t.shape, 100e5)}, FINE,
                  SensorErrors.none(), np.random.default_rng(0))
    np.testing.assert_array_equal(out["time"], np.arange(250) / 500.0)
    np.testing.assert_array_equal(out["position_command"], cmd[::4].astype(np.float32).astype(np.float64))
    assert len(out["p1"]) == 250


def test_acquire_refuses_a_grid_that_is_not_the_simulation_rate():
    t = np.arange(100) / 1000.0
    with pytest.raises(BadInputError, match="uniform 2000 Hz grid"):
        acquire({"time": t}, FINE, SensorErrors.none(), np.random.default_rng(0))


def test_first_order_lag_matches_the_step_response():
    dt, tau = 1e-3, 0.25
    t = np.arange(2000) * dt
    y = first_order_lag(np.ones_like(t), dt, tau, y0=0.0)
    np.testing.assert_allclose(y, 1 - np.exp(-t / tau), atol=1e-12)


def test_flowmeter_settles_within_its_accuracy_and_shows_its_update_rate_and_resolution():
    meter = DigitalFlowmeter()
    t = np.arange(0, 12.0, 1e-3)
    q = 2.0 * LPM
    shown = meter.measure(t, np.full(t.shape, q), 0.0, np.random.default_rng(3))
    steady = shown[t > 10 * meter.time_constant]
    assert abs(np.mean(steady) - q) < meter.accuracy(q)
    np.testing.assert_allclose(shown / meter.resolution, np.rint(shown / meter.resolution), atol=1e-9)
    changes = np.count_nonzero(np.diff(shown))
    assert changes <= meter.update_rate * t[-1]
    # the lag: at one time constant after a step from zero, 63 % of the step (0.5 % band for noise/rounding)
    step = meter.measure(t, np.where(t >= 1.0, q, 0.0), 0.0, np.random.default_rng(4))
    at_tau = step[(t >= 2.0) & (t < 2.0 + 1 / meter.update_rate)]
    assert np.mean(at_tau) == pytest.approx((1 - np.exp(-1)) * q, abs=0.01 * q + meter.resolution)


def test_steady_flow_extrapolates_a_meter_that_has_not_settled():
    tau = 1.0
    t = np.arange(0, 3.0, 1e-2)
    reading = 2.0 - 1.5 * np.exp(-t / tau)  # 2.0 is the steady value; the last sample shows 1.93
    assert steady_flow(t, reading, (0.5, 3.0), tau) == pytest.approx(2.0, rel=1e-10)
    assert reading[-1] < 1.94


def test_load_actuator_holds_its_target_and_has_its_bandwidth():
    la = LoadActuator()
    t = np.arange(0, 2.0, 2.5e-4)
    held = la.force(t, 50e3, np.zeros_like(t), np.ones_like(t))
    np.testing.assert_allclose(held, 50e3)
    ramp_in = la.force(t, 50e3, np.zeros_like(t), np.clip(t / 0.5, 0, 1))
    assert ramp_in[0] == 0.0 and ramp_in[-1] == pytest.approx(50e3, rel=1e-9)
    # the force loop is first order: a target sine at its bandwidth comes through at 1/sqrt(2)
    f = la.bandwidth
    cmd_force = la.force(t, 1.0, np.zeros_like(t), np.sin(2 * np.pi * f * t))
    keep = t > 1.0
    basis = np.column_stack([np.sin(2 * np.pi * f * t[keep]), np.cos(2 * np.pi * f * t[keep])])
    coef, *_ = np.linalg.lstsq(basis, cmd_force[keep], rcond=None)
    assert np.hypot(*coef) == pytest.approx(1 / np.sqrt(2), rel=1e-3)
    # motion against the load actuator shows as a force error Z v once the loop has settled
    moving = la.force(t, 50e3, 0.01 * t, np.ones_like(t))
    assert moving[-1] == pytest.approx(50e3 - la.velocity_feedthrough * 0.01, rel=1e-4)


def test_reducer_pressurises_slowly_to_its_set_point_with_droop():
    red = PressureReducer()
    t = np.arange(0, 4.0, 1e-3)
    ps = red.supply(t, 300e5, np.zeros_like(t))
    assert ps[0] == pytest.approx(red.initial_fraction * red.nominal_supply)
    assert ps[t >= red.pressurisation_time + 0.2][0] == pytest.approx(300e5, rel=1e-6)
    drawn = red.supply(t, 300e5, np.full(t.shape, 10 * LPM))
    assert drawn[-1] == pytest.approx(300e5 - red.droop * 10 * LPM, rel=1e-6)
    set_points = [red.set_point(0.9, np.random.default_rng(i)) for i in range(400)]
    assert np.std(set_points) == pytest.approx(red.setting_error, rel=0.15)
