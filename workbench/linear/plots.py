"""Figures of a linear analysis: Bode diagrams and step responses (python-control computes them, matplotlib
draws), the pole map, and sweep plots. Each function returns a matplotlib Figure."""

from __future__ import annotations

import math
from collections.abc import Sequence

import control as ct
import numpy as np

from workbench.linear.analysis import PointAnalysis

BODE_OMEGA = np.logspace(-1, 4.5, 800)  # rad/s: 0.016 Hz .. 5 kHz


def _figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (7.0, 5.0)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(rows, cols, figsize=size, squeeze=False)


def bode_figure(point: PointAnalysis, names: Sequence[str] = ("closed_loop", "loop", "spool_to_rod_velocity")):
    """Magnitude (dB, each normalised to its own DC or 1 rad/s gain) and phase of the named systems."""
    fig, axes = _figure(2, 1, (7.0, 6.0))
    mag_ax, phase_ax = axes[0, 0], axes[1, 0]
    for name in names:
        response = ct.frequency_response(point.systems[name], BODE_OMEGA)
        hz = BODE_OMEGA / (2 * math.pi)
        mag = np.abs(np.ravel(response.complex))
        ref = mag[np.argmin(np.abs(BODE_OMEGA - 1.0))]
        mag_ax.semilogx(hz, 20 * np.log10(mag / ref), label=name.replace("_", " "))
        phase_ax.semilogx(hz, np.degrees(np.unwrap(np.angle(np.ravel(response.complex)))))
    mag_ax.set_ylabel("magnitude re 1 rad/s (dB)")
    phase_ax.set_ylabel("phase (deg)")
    phase_ax.set_xlabel("frequency (Hz)")
    for ax in (mag_ax, phase_ax):
        ax.grid(True, which="both", alpha=0.3)
        _plain_ticks(ax.xaxis)
    mag_ax.legend(fontsize=8)
    s = point.summary
    mag_ax.set_title(f"Bode: GM {_fmt(s.gain_margin_db)} dB, PM {_fmt(s.phase_margin_deg)} deg, "
                     f"bandwidth {_fmt(s.bandwidth_hz)} Hz")
    fig.tight_layout()
    return fig


def pole_map_figure(point: PointAnalysis):
    """Closed-loop poles and zeros (python-control's `pole_zero_map`), on a symmetric-log real axis."""
    fig, axes = _figure(1, 1, (7.0, 5.0))
    ax = axes[0, 0]
    from workbench.linear.analysis import balanced

    pz = ct.pole_zero_map(balanced(point.systems["closed_loop"]))
    poles, zeros = np.asarray(pz.poles), np.asarray(pz.zeros)
    ax.scatter(poles.real, poles.imag, marker="x", label="poles")
    ax.scatter(zeros.real, zeros.imag, marker="o", facecolors="none", edgecolors="C1", label="zeros")
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_yscale("symlog", linthresh=1.0)
    _plain_ticks(ax.xaxis, ax.yaxis)
    ax.set_xlabel("real (1/s)")
    ax.set_ylabel("imaginary (rad/s)")
    ax.axvline(0.0, color="k", lw=0.5)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"closed loop command -> rod position: omega_h {_fmt(point.summary.omega_h)} rad/s, "
                 f"zeta_h {_fmt(point.summary.zeta_h)}")
    fig.tight_layout()
    return fig


def step_figure(point: PointAnalysis, duration: float = 2.0):
    """Unit step of command -> rod position (python-control's `step_response`)."""
    fig, axes = _figure(1, 1, (7.0, 4.0))
    times = np.linspace(0.0, duration, 1001)
    response = ct.step_response(point.systems["closed_loop"], T=times)
    axes[0, 0].plot(response.time, np.ravel(response.outputs))
    axes[0, 0].set_xlabel("time (s)")
    axes[0, 0].set_ylabel("rod position / command")
    axes[0, 0].grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def stiffness_figure(model, point: PointAnalysis):
    """Dynamic stiffness |load force / rod position| of the closed loop over frequency."""
    from workbench.linear import transfer

    fig, axes = _figure(1, 1, (7.0, 4.0))
    ax = axes[0, 0]
    k = transfer.dynamic_stiffness(model, point.trim, BODE_OMEGA)
    ax.loglog(BODE_OMEGA / (2 * math.pi), k * 1e-6)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("dynamic stiffness (N/um)")
    ax.grid(True, which="both", alpha=0.3)
    _plain_ticks(ax.xaxis, ax.yaxis)
    s = point.summary
    ax.set_title(f"closed-loop dynamic stiffness: minimum {s.min_dynamic_stiffness * 1e-6:.3g} N/um at "
                 f"{s.min_dynamic_stiffness_hz:.3g} Hz")
    fig.tight_layout()
    return fig


def sweep_figure(values: Sequence[float], points: Sequence[PointAnalysis], label: str):
    """Pressure gains, the leakage feature, the hydraulic mode and the margins along a sweep."""
    fig, axes = _figure(2, 2, (9.0, 7.0))
    x = np.asarray(values, float)
    s = [p.summary for p in points]
    ax = axes[0, 0]
    ax.plot(x, [v.Kp_system * 1e-8 for v in s], "o-", label="system, rod blocked")
    ax.plot(x, [v.Kp * 1e-8 for v in s], "s--", label="valve Kq/Kc")
    ax.set_ylabel("pressure gain (bar/mm)")
    ax.set_yscale("log")
    _plain_ticks(ax.yaxis)
    ax.legend(fontsize=8)
    axes[0, 1].plot(x, [v.leak_feature * 1e8 for v in s], "o-")
    axes[0, 1].set_ylabel("f_HALeak = RMS x_s / RMS dp (mm/bar)")
    axes[1, 0].plot(x, [v.omega_h / (2 * math.pi) for v in s], "o-", label="f_h (Hz)")
    axes[1, 0].plot(x, [v.bandwidth_hz or np.nan for v in s], "s--", label="bandwidth (Hz)")
    axes[1, 0].legend(fontsize=8)
    axes[1, 1].plot(x, [v.phase_margin_deg or np.nan for v in s], "o-", label="phase margin (deg)")
    axes[1, 1].plot(x, [v.gain_margin_db or np.nan for v in s], "s--", label="gain margin (dB)")
    axes[1, 1].legend(fontsize=8)
    for ax in axes.ravel():
        ax.set_xlabel(label)
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def _plain_ticks(*axes) -> None:
    """Plain tick labels ('1e+03') instead of mathtext on log axes: several times faster to render."""
    from matplotlib.ticker import FuncFormatter

    formatter = FuncFormatter(lambda v, _: f"{v:g}")
    for axis in axes:
        axis.set_major_formatter(formatter)
        axis.set_minor_formatter(FuncFormatter(lambda v, _: ""))


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3g}"
