"""Flight scenarios (workbench.simulation.flight): statistics, ISA, schedules, thermal model, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench_data.errors import BadInputError
from workbench.simulation.flight import PHASES, FlightConfig, draw_flight, isa


def test_durations_uniform_between_6_and_10_hours():
    d = np.array([draw_flight(s).duration_h for s in range(400)])
    assert d.min() >= 6.0 and d.max() <= 10.0
    # U(6, 10): mean 8, std 4/sqrt(12) = 1.155; 400 draws -> standard error of the mean 0.058
    assert abs(d.mean() - 8.0) < 0.25
    assert abs(d.std() - 4.0 / math.sqrt(12.0)) < 0.12
    # both halves of the range are populated like a uniform (binomial, 400 draws: 200 +- 10 per sigma)
    assert 160 < np.sum(d < 8.0) < 240


def test_isa_lapse_rate_and_standard_values():
    t0, p0, rho0 = isa(0.0)
    assert t0 == pytest.approx(288.15) and p0 == pytest.approx(101325.0) and rho0 == pytest.approx(1.225, abs=1e-3)
    t1, _, _ = isa(1000.0)
    assert t0 - t1 == pytest.approx(6.5, rel=1e-12)  # ISA: -6.5 K/km in the troposphere
    t11, p11, rho11 = isa(11000.0)
    assert t11 == pytest.approx(216.65) and p11 == pytest.approx(22632.0, rel=1e-3)  # ICAO standard table
    assert rho11 == pytest.approx(0.3639, rel=1e-3)
    t12, _, _ = isa(12000.0)
    assert t12 == pytest.approx(216.65)  # isothermal above the tropopause
    # an ISA+20 day: 20 K warmer at every altitude, same pressure, density lower by the temperature ratio
    tw, pw, rw = isa(5000.0, 20.0)
    ts, ps, rs = isa(5000.0)
    assert tw - ts == pytest.approx(20.0) and pw == pytest.approx(ps) and rw == pytest.approx(rs * ts / tw)


def test_phases_contiguous_and_cover_the_flight():
    f = draw_flight(7)
    assert tuple(ph.name for ph in f.phases) == PHASES
    assert f.phases[0].start == 0.0 and f.phases[-1].end == pytest.approx(f.duration)
    for a, b in zip(f.phases[:-1], f.phases[1:], strict=True):
        assert a.end == pytest.approx(b.start)
    cruise = f.phase("cruise")
    assert f.altitude(cruise.start + 10.0) == pytest.approx(f.cruise_altitude)
    assert 10000.0 <= f.cruise_altitude <= 12000.0


def test_dynamic_pressure_per_phase_by_hand():
    f = draw_flight(11)
    cruise = f.phase("cruise")
    t = cruise.start + 0.5 * cruise.duration
    temp, _, rho = isa(f.cruise_altitude, f.delta_isa)
    v = f.cruise_mach * math.sqrt(1.4 * 287.05287 * temp)  # Mach-held cruise
    assert f.true_airspeed(t) == pytest.approx(v, rel=1e-9)
    assert f.dynamic_pressure(t) == pytest.approx(0.5 * rho * v * v, rel=1e-9)
    # climb below the Mach limit: 150 m/s EAS, so q = rho0 EAS^2 / 2 whatever the altitude
    climb = f.phase("climb")
    t_low = climb.start + 0.1 * climb.duration
    assert f.dynamic_pressure(t_low) == pytest.approx(0.5 * 1.225 * 150.0**2, rel=2e-3)
    # phase ordering of q: highest in climb, lowest on the runway (take-off roll start, landing roll-out end)
    q = {ph.name: float(f.dynamic_pressure(ph.start + 0.5 * ph.duration)) for ph in f.phases}
    assert q["takeoff"] < q["approach"] < q["climb"] and q["landing"] < q["approach"]
    assert 5e3 < q["cruise"] < 16e3  # a wide-body at M 0.8+ and 10-12 km


def test_ground_temperature_and_oil_thermal_model():
    temps = np.array([draw_flight(s).ground_temperature - 273.15 for s in range(300)])
    assert temps.min() >= -30.0 and temps.max() <= 45.0
    assert abs(np.mean(temps) - 15.0) < 2.5 and 9.0 < np.std(temps) < 14.0
    f = draw_flight(5)
    c = FlightConfig()
    warm = c.oil_heat_rise * (1.0 - math.exp(-c.taxi_out_s / c.oil_time_constant))
    assert f.oil_temperature(0.0) == pytest.approx(f.ground_temperature + warm)
    # after hours in cruise the oil settles at the total air temperature + the heat rise (tau = 30 min)
    cruise = f.phase("cruise")
    t = cruise.end - 1.0
    assert f.oil_temperature(t) == pytest.approx(f.air_total_temperature(t) + c.oil_heat_rise, abs=0.5)


def test_angle_of_attack_lift_balance():
    f = draw_flight(3)
    c = f.config
    cruise = f.phase("cruise")
    t = cruise.start + 100.0
    cl = f.mass(t) * 9.80665 / (f.dynamic_pressure(t) * c.wing_area)
    assert f.angle_of_attack(t) == pytest.approx((cl - c.cl0_clean) / c.lift_slope)
    assert f.angle_of_attack(1.0) == 0.0  # on the runway before rotation
    assert 0.0 < math.degrees(float(f.angle_of_attack(t))) < 6.0


def test_flight_is_a_pure_function_of_its_seed_and_windows_extend():
    a, b = draw_flight(42), draw_flight(42)
    assert a == b and draw_flight(43).duration != a.duration
    t0 = a.phase("approach").start + 30.0
    short, long = a.window_inputs(t0, 2.0), b.window_inputs(t0, 4.0)
    n = short.time.size
    for name in ("position_command", "gust_velocity", "attachment_displacement", "attachment_velocity"):
        np.testing.assert_array_equal(short.values[name], long.values[name][:n])
    assert short.values["dynamic_pressure"][0] == pytest.approx(float(a.dynamic_pressure(t0)))


def test_command_activity_follows_the_phase_statistics():
    f = draw_flight(9)
    # cruise is the quietest phase, approach among the busiest (rates and amplitudes of the profiles)
    def spread(name):
        ph = f.phase(name)
        vals = [np.std(f.window_inputs(ph.start + k * 20.0, 20.0).values["position_command"]) for k in range(4)]
        return float(np.mean(vals))
    assert spread("cruise") < spread("approach")


def test_bad_flight_inputs():
    with pytest.raises(BadInputError, match="seed: must be a non-negative integer"):
        draw_flight(-1)
    f = draw_flight(1)
    with pytest.raises(BadInputError, match="t_start"):
        f.window_inputs(f.duration + 10.0, 1.0)
    with pytest.raises(BadInputError, match="duration_range_h"):
        FlightConfig(duration_range_h=(8.0, 6.0))
