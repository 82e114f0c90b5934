"""Table-1 features (phm.features) on synthetic signals with answers known by hand, and f_HALeak on the model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench_data.errors import BadInputError
from phm.features import CHANNELS_USED, FeatureSpec, moving_ac_rms, moving_rms, window_features

DT = 1e-3
T = np.arange(0.0, 4.0, DT)  # 4 s at 1 kHz: integer numbers of periods of every sine below in each 1 s window


def _signals(**over):
    base = {name: np.zeros_like(T) for name in CHANNELS_USED}
    base["rod_lvdt_v1"] = np.full_like(T, 3.5)
    base["rod_lvdt_v2"] = np.full_like(T, 3.5)
    base.update(over)
    return base


def _sine(amp, f, phase=0.0):
    return amp * np.sin(2 * np.pi * f * T + phase)


def test_moving_rms_against_a_loop():
    x = np.random.default_rng(0).normal(size=300)
    n = 50
    ref = np.array([math.sqrt(np.mean(x[k - n + 1:k + 1] ** 2)) for k in range(n - 1, x.size)])
    np.testing.assert_allclose(moving_rms(x, n), ref, rtol=1e-10)
    ref_ac = np.array([np.std(x[k - n + 1:k + 1]) for k in range(n - 1, x.size)])
    np.testing.assert_allclose(moving_ac_rms(x + 5.0, n), ref_ac, rtol=1e-8)
    with pytest.raises(BadInputError, match="window: needs 1 <= n <= 300 samples, got 301"):
        moving_rms(x, 301)


def test_servo_valve_gain_features_of_sines():
    # i_sv = i1 + i2 = 2 mA sin(5 Hz t) + 1 mA bias; x_sv = 40 um sin(5 Hz t) + 5 um null offset
    i1 = _sine(1e-3, 5.0) + 0.5e-3
    x = _sine(40e-6, 5.0) + 5e-6
    f = window_features(_signals(coil_current_1=i1, coil_current_2=i1, spool_position=x), DT)
    assert f["f_SVfb"] == pytest.approx(40e-6 / 2e-3, rel=1e-9)  # AC RMS ratio: the biases do not count
    assert f["f_SVtm"] == pytest.approx(2e-3 / 40e-6, rel=1e-9)
    # null bias: |mean(i1 + i2)| / (2 x rated) = 1 mA / 20 mA (mean over the samples with a full 1 s RMS window:
    # 3001 samples, not a whole number of periods, hence the 2e-5 relative remainder of the sine)
    assert f["f_SVjpd"] == pytest.approx(1e-3 / 20e-3, rel=3e-5)
    assert f["f_SVjpd"] == pytest.approx(abs(np.mean(2 * i1[999:])) / 20e-3, rel=1e-12)


def test_jet_pipe_blockage_feature_static_over_dynamic_gain():
    # two lines: the spool follows the current with gain g1 at 2 Hz and g2 at 40 Hz (a lagging spool: g2 < g1)
    g1, g2, f1, f2 = 0.02, 0.012, 2.0, 40.0
    i = _sine(1e-3, f1) + _sine(1e-3, f2, 0.3)
    x = g1 * _sine(1e-3, f1) + g2 * _sine(1e-3, f2, 0.3)
    f = window_features(_signals(coil_current_1=i, spool_position=x), DT)
    static = math.sqrt((g1**2 + g2**2) / 2)  # AC RMS of x over AC RMS of i (equal-amplitude lines)
    s1, s2 = (2 * math.sin(math.pi * fk * 0.01) for fk in (f1, f2))  # a 10 ms difference scales a line by these
    dynamic = math.sqrt((g1 * s1) ** 2 + (g2 * s2) ** 2) / math.sqrt(s1**2 + s2**2)
    assert f["f_SVjpo"] == pytest.approx(static / dynamic, rel=2e-3)
    assert f["f_SVjpo"] > 1.0
    # a spool without lag (same gain at every frequency): exactly 1
    same = window_features(_signals(coil_current_1=i, spool_position=0.02 * i), DT)
    assert same["f_SVjpo"] == pytest.approx(1.0, rel=1e-9)


def test_lvdt_feature_is_the_sum_voltage_deficit():
    v1 = 3.5 * (1 + 0.2) * (1 - 0.1)  # rod at +20 % of full scale, 10 % of secondary 1 shorted
    v2 = 3.5 * (1 - 0.2)
    f = window_features(_signals(rod_lvdt_v1=np.full_like(T, v1), rod_lvdt_v2=np.full_like(T, v2)), DT,
                        FeatureSpec(lvdt_sum_voltage=7.0))
    assert f["f_LVDT"] == pytest.approx(1 - (v1 + v2) / 7.0) and f["f_LVDT"] == pytest.approx(0.1 * 1.2 / 2)
    assert window_features(_signals(), DT)["f_LVDT"] == pytest.approx(0.0, abs=1e-15)


def test_leakage_feature_only_at_low_rod_speed():
    # slow half: x_sv = 10 um sin, dP = 50 bar sin; fast half: the rod ramps at 20 mm/s and the ratio changes
    slow = T < 2.0
    x = np.where(slow, _sine(10e-6, 3.0), _sine(30e-6, 3.0))
    dp = _sine(50e5, 3.0, 0.5)
    rod = np.where(slow, 1e-3 * np.sin(2 * np.pi * 0.05 * T) * 0.0, 0.02 * (T - 2.0))
    f = window_features(_signals(spool_position=x, delta_p=dp, rod_position=rod), DT,
                        FeatureSpec(rod_speed_threshold=2e-3))
    # trailing windows of the slow samples lie in the slow half (samples 999..1989 of 4000, the speed filter
    # looks 10 ms ahead): the ratio is exactly 10 um / 50 bar there
    assert f["f_HALeak"] == pytest.approx(10e-6 / 50e5, rel=1e-9)
    fast = window_features(_signals(spool_position=x, delta_p=dp, rod_position=0.02 * T), DT)
    assert math.isnan(fast["f_HALeak"])


def test_leakage_feature_skips_rms_windows_that_hold_a_manoeuvre():
    """A 50 ms re-trim at t = 2 s (rod at 20 mm/s, spool kicked to 200 um) inside otherwise slow holding: every
    sample whose 1 s RMS window holds the re-trim is left out, so the value is the holding ratio 10 um / 50 bar
    exactly; counting each slow sample on its own (the window still holds the kick) would raise it."""
    burst = (T >= 2.0) & (T < 2.05)
    x = np.where(burst, 200e-6, _sine(10e-6, 3.0))
    dp = _sine(50e5, 3.0, 0.5)
    rod = np.where(T < 2.0, 0.0, 0.02 * np.minimum(T - 2.0, 0.05))  # moves 1 mm during the burst, then holds
    f = window_features(_signals(spool_position=x, delta_p=dp, rod_position=rod), DT,
                        FeatureSpec(rod_speed_threshold=2e-3))
    assert f["f_HALeak"] == pytest.approx(10e-6 / 50e5, rel=1e-9)
    per_sample = (moving_rms(x, 1000) / moving_rms(dp, 1000))[np.abs(np.gradient(rod, DT))[999:] <= 2e-3]
    assert per_sample.mean() > 1.5 * 10e-6 / 50e5  # the old per-sample rule is contaminated by the kick


def test_standby_feature_is_the_orifice_coefficient():
    # dP = k v^2 sign(v) for v = V sin: RMS(dP) = k V^2 sqrt(3/8), RMS(v) = V / sqrt(2)
    k, V = 2e10, 0.01
    pos = -V / (2 * np.pi * 2.0) * np.cos(2 * np.pi * 2.0 * T)
    v = V * np.sin(2 * np.pi * 2.0 * T)
    f = window_features(_signals(b_rod_position=pos, b_delta_p=k * v * np.abs(v)), DT)
    # the 20 ms central difference reads the 2 Hz speed low by sinc(2 pi f 10 ms): (RMS v)^2 by its square
    sinc = math.sin(2 * np.pi * 2.0 * 0.01) / (2 * np.pi * 2.0 * 0.01)
    assert f["f_HAsb"] == pytest.approx(k * math.sqrt(3 / 8) * 2 / sinc**2, rel=2e-3)


def test_features_need_the_sensor_channels():
    sig = _signals()
    del sig["b_delta_p"]
    with pytest.raises(BadInputError, match="missing channel 'b_delta_p'"):
        window_features(sig, DT)
    with pytest.raises(BadInputError, match="shorter than the 1 s moving-RMS window"):
        window_features({k: v[:500] for k, v in _signals().items()}, DT)


def test_leakage_feature_linear_in_leak_flow_on_the_model():
    """f_HALeak on the model at 30 % of stall load, slow position commands: linear in the leakage flow,
    R^2 >= 0.99 over 0-6 L/min at 270 bar (the healthy seal's 0.1 L/min as the first point)."""
    from workbench.model import ModelConfig, ParameterSet, build_model
    from workbench.model.leakage import gap_for_leak_flow, leak_flow
    from workbench.simulation import InputSignals, simulate

    model = build_model(ModelConfig(standby=True, load="bench"))
    p0 = ParameterSet.nominal()
    load = 0.3 * p0["piston_area_extend"] * 345e5
    t = np.linspace(0.0, 4.0, 8001)
    cmd = 1e-3 * np.sin(2 * np.pi * 0.1 * t) + 0.2e-3 * np.sin(2 * np.pi * 1.3 * t)
    leaks, feats = [], []
    for q in (0.0, 1.5, 3.0, 4.5, 6.0):
        p = p0 if q == 0 else p0.replace(h_leak=gap_for_leak_flow(q / 60000.0, p0))
        r = simulate(model, p, InputSignals(t, {"position_command": cmd, "load_force": load}), rtol=1e-5)
        f = window_features({c: r[c] for c in CHANNELS_USED}, 1e-3)
        leaks.append(leak_flow(p["h_leak"], 270e5, p) * 60000.0)
        feats.append(f["f_HALeak"])
    slope, icpt = np.polyfit(leaks, feats, 1)
    fit = np.polyval([slope, icpt], leaks)
    r2 = 1 - np.sum((np.array(feats) - fit) ** 2) / np.sum((np.array(feats) - np.mean(feats)) ** 2)
    assert slope > 0 and r2 >= 0.99
    assert feats[-1] > 4 * feats[0]  # the feature grows several-fold from healthy to 6 L/min
