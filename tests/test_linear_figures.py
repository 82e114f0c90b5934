"""Figures that can be checked (issue 20): the numbers drawn are the numbers the tables state.

The Bode diagram is in absolute magnitude (dB re 1) with the margins marked at python-control's crossovers; the
pole map is in Hz with readable decade ticks and the hydraulic pair ringed; the sweep panels have labelled axes
with several ticks; a fit overlay has a residual panel holding measured - model. The textbook model of
test_linear_textbook keeps these fast.
"""

from __future__ import annotations

import math

import matplotlib
import numpy as np
import pytest
from test_linear_textbook import MODEL, PARAMS, op

from workbench.linear import analysis, plots

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def point():
    return analysis.analyze_point(MODEL, PARAMS, op())


def test_the_bode_magnitude_is_absolute_and_the_margins_are_drawn_where_they_are(point):
    import control as ct

    s = point.summary
    fig = plots.bode_figure(point)
    mag_ax, phase_ax = fig.axes
    assert mag_ax.get_ylabel() == "magnitude (dB re 1)"
    loop = mag_ax.lines[0]
    hz, db = loop.get_data()
    # dB re 1: the drawn curve is 20 log10 |L(j w)| itself, not normalised to a reference gain
    w = 2 * math.pi * hz[100]
    g = complex(np.ravel(ct.frequency_response(point.systems["loop"], [w]).complex)[0])
    expected = 20 * math.log10(abs(g))
    assert db[100] == pytest.approx(expected, abs=1e-9)
    # the 0 dB crossing of the drawn curve is the gain crossover the margins table states (within the grid)
    k = int(np.flatnonzero(np.diff(np.sign(db)))[0])
    assert hz[k] <= s.gain_crossover_hz * 1.01 and hz[k + 1] >= s.gain_crossover_hz / 1.01
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    if math.isfinite(s.gain_margin_db):
        assert f"GM {s.gain_margin_db:.1f} dB\nat {s.phase_crossover_hz:.3g} Hz" in texts
    assert f"PM {s.phase_margin_deg:.1f} deg\nat {s.gain_crossover_hz:.3g} Hz" in texts
    # the drawn loop phase at the gain crossover reads -180 + PM
    phase_hz, phase = phase_ax.lines[0].get_data()
    at = float(np.interp(np.log(s.gain_crossover_hz), np.log(phase_hz), phase))
    assert at == pytest.approx(-180.0 + s.phase_margin_deg, abs=1.0)


def test_the_pole_map_is_in_hz_with_a_few_readable_ticks_and_rings_the_hydraulic_pair(point):
    s = point.summary
    fig = plots.pole_map_figure(point)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "real part / 2 pi (Hz)" and ax.get_ylabel() == "imaginary part / 2 pi (Hz)"
    fig.canvas.draw()
    for axis in (ax.xaxis, ax.yaxis):
        labels = [t.get_text() for t in axis.get_ticklabels() if t.get_text()]
        assert 3 <= len(labels) <= 13 and "0" in labels
        assert all(len(label) <= 5 for label in labels)  # "−10k", "100": no "1e+04" or overlapping mathtext
    ring = ax.collections[2].get_offsets()
    fh = s.omega_h / (2 * math.pi)
    assert np.hypot(*ring[0]) == pytest.approx(fh, rel=1e-9)


def test_every_sweep_panel_has_labelled_axes_and_several_ticks():
    from test_linear_textbook import parse_sweep

    spec = parse_sweep("leak=0:2 L/min:3", ())
    points = analysis.sweep(MODEL, PARAMS, op(), spec)
    fig = plots.sweep_figure(spec.display, points, f"{spec.key} ({spec.unit})")
    fig.canvas.draw()
    for ax in fig.axes:
        assert ax.get_ylabel(), "every panel names its quantity"
        assert "(" in ax.get_ylabel() and ")" in ax.get_ylabel(), "and its unit"
        assert sum(1 for t in ax.get_yticklabels() if t.get_text()) >= 3
    for ax in fig.axes[:4]:
        assert ax.get_xlabel() == "leak (L/min)"


def test_a_fit_overlay_has_a_residual_panel_of_measured_minus_model():
    from identification.report import overlay_residual_figure
    from identification.validation import ChannelFit, RunSimulation

    t = np.linspace(0, 1, 200)
    measured = {"rod_position": 5e-3 * np.sin(2 * np.pi * t), "delta_p": 1e6 * np.cos(2 * np.pi * t)}
    simulated = {"rod_position": 4.9e-3 * np.sin(2 * np.pi * t), "delta_p": 1.02e6 * np.cos(2 * np.pi * t)}
    sim = RunSimulation("T04-load60", t, measured, simulated)
    fits = [ChannelFit("T04-load60", c, 97.0, 0.0, 0.0, 1) for c in measured]
    fig = overlay_residual_figure(sim, fits)
    assert len(fig.axes) == 4  # overlay and residual per channel
    residual = fig.axes[1].lines[0].get_ydata()
    np.testing.assert_allclose(residual, (measured["rod_position"] - simulated["rod_position"]) * 1e3)  # mm
    assert fig.axes[1].get_ylabel() == "residual [mm]" and fig.axes[3].get_ylabel() == "residual [bar]"
    assert "held-out run T04-load60" in fig.axes[0].get_title()
