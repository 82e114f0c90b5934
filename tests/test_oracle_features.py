"""Table-1 features (phm.features) against RMS ratios computed directly from simulated signals (issue 23).

One simulated bench record of the model with a leaking seal (3 L/min at 270 bar): the reference values are
written here with plain loops over explicit 1 s windows (`numpy.mean` / `numpy.std` of each slice), not with
the cumulative sums of `phm.features`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from phm.features import CHANNELS_USED, FeatureSpec, window_features

DT = 1e-3  # s, the record's sample interval
N = 1000  # samples per 1 s moving window (seed 4.1)


@pytest.fixture(scope="module")
def record():
    from workbench.model import ModelConfig, ParameterSet, build_model
    from workbench.model.leakage import gap_for_leak_flow
    from workbench.simulation import InputSignals, simulate

    model = build_model(ModelConfig(standby=True, load="bench"))
    p0 = ParameterSet.nominal()
    p = p0.replace(h_leak=gap_for_leak_flow(3.0 / 60000.0, p0))
    t = np.arange(0.0, 3.0 + DT / 2, DT)
    cmd = 1e-3 * np.sin(2 * np.pi * 0.1 * t) + 0.2e-3 * np.sin(2 * np.pi * 1.3 * t)
    load = 0.3 * p0["piston_area_extend"] * 345e5
    r = simulate(model, p, InputSignals(t, {"position_command": cmd, "load_force": load}), rtol=1e-5)
    return {c: np.asarray(r[c], float) for c in CHANNELS_USED}


def _windows(x: np.ndarray):
    """The trailing 1 s window of every sample that has one."""
    return [x[k - N + 1:k + 1] for k in range(N - 1, x.size)]


def _rms(w: np.ndarray) -> float:
    return math.sqrt(float(np.mean(w * w)))


def test_leakage_feature_is_the_mean_rms_ratio_of_spool_position_to_delta_p_while_the_rod_is_slow(record):
    x, dp, rod = record["spool_position"], record["delta_p"], record["rod_position"]
    spec = FeatureSpec()
    h = int(round(spec.speed_diff_s / (2 * DT)))  # 10 samples either side: a central difference over 20 ms
    speeds = []
    for k in range(rod.size):
        j = min(max(k, h), rod.size - 1 - h)  # the ends take the nearest central difference
        speeds.append((rod[j + h] - rod[j - h]) / (2 * h * DT))
    speeds = np.abs(np.array(speeds))
    ratios = []
    for k, (wx, wdp) in enumerate(zip(_windows(x), _windows(dp), strict=True), start=N - 1):
        if max(speeds[k - N + 1:k + 1]) <= spec.rod_speed_threshold:  # slow throughout the 1 s window
            ratios.append(_rms(wx) / _rms(wdp))
    assert len(ratios) > 100  # the record has slow stretches to average over
    assert (speeds > spec.rod_speed_threshold).any()  # ... and fast ones the rule must leave out
    expected = float(np.mean(ratios))
    got = window_features(record, DT, spec)["f_HALeak"]
    assert got == pytest.approx(expected, rel=1e-9)
    # a physical order of magnitude: micrometres of spool per tens of bar of load pressure
    assert 1e-12 < got < 1e-9


def test_servo_valve_gain_features_are_mean_ac_rms_ratios(record):
    x = record["spool_position"]
    i = record["coil_current_1"] + record["coil_current_2"]
    ratios = [float(np.std(wx)) / float(np.std(wi)) for wx, wi in zip(_windows(x), _windows(i), strict=True)]
    inverse = [float(np.std(wi)) / float(np.std(wx)) for wx, wi in zip(_windows(x), _windows(i), strict=True)]
    f = window_features(record, DT)
    assert f["f_SVfb"] == pytest.approx(float(np.mean(ratios)), rel=1e-6)
    assert f["f_SVtm"] == pytest.approx(float(np.mean(inverse)), rel=1e-6)
    # null bias: the held current over twice the rated coil current, over the samples with a full window
    assert f["f_SVjpd"] == pytest.approx(abs(float(np.mean(i[N - 1:]))) / 20e-3, rel=1e-9)
