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


def _shift_phase(phase_deg: np.ndarray, at: int | None, target: float | None) -> np.ndarray:
    """The unwrapped phase moved by whole turns so that it reads `target` at index `at` (the phase margin's
    -180 + PM at the gain crossover), else so that it starts in (-360, 0]."""
    if at is not None and target is not None:
        return phase_deg - 360.0 * np.round((phase_deg[at] - target) / 360.0)
    return phase_deg - 360.0 * np.ceil(phase_deg[0] / 360.0)


def bode_figure(point: PointAnalysis, names: Sequence[str] = ("loop", "closed_loop")):
    """Bode diagram in absolute magnitude (dB re 1) of the loop broken at the position error and of the closed
    loop command -> rod position, with the 0 dB and -180 deg lines and the gain and phase margins marked where
    python-control found them (the figure shows the same numbers as the margins table)."""
    fig, axes = _figure(2, 1, (7.0, 6.0))
    mag_ax, phase_ax = axes[0, 0], axes[1, 0]
    s = point.summary
    hz = BODE_OMEGA / (2 * math.pi)
    labels = {"loop": "loop L (broken at the position error)", "closed_loop": "closed loop, command to rod"}
    for name in names:
        g = np.ravel(ct.frequency_response(point.systems[name], BODE_OMEGA).complex)
        mag_db = 20 * np.log10(np.abs(g))
        phase = np.degrees(np.unwrap(np.angle(g)))
        if name == "loop":
            at = int(np.argmin(np.abs(hz - s.gain_crossover_hz))) if s.gain_crossover_hz else None
            target = -180.0 + s.phase_margin_deg if at is not None and math.isfinite(s.phase_margin_deg) else None
            phase = _shift_phase(phase, at, target)
            loop_mag, loop_phase = mag_db, phase
        else:
            phase = _shift_phase(phase, None, None)
        mag_ax.semilogx(hz, mag_db, label=labels.get(name, name.replace("_", " ")))
        phase_ax.semilogx(hz, phase)
    mag_ax.axhline(0.0, color="k", lw=0.7)
    phase_ax.axhline(-180.0, color="k", lw=0.7)
    if "loop" in names:
        if s.phase_crossover_hz and math.isfinite(s.gain_margin_db):
            f = s.phase_crossover_hz
            level = float(np.interp(np.log(f), np.log(hz), loop_mag))
            mag_ax.annotate("", xy=(f, 0.0), xytext=(f, level), arrowprops={"arrowstyle": "<->", "color": "C3"})
            mag_ax.text(f * 1.1, level / 2, f"GM {s.gain_margin_db:.1f} dB\nat {f:.3g} Hz", color="C3", fontsize=8)
            phase_ax.axvline(f, color="C3", lw=0.6, ls=":")
        if s.gain_crossover_hz and math.isfinite(s.phase_margin_deg):
            f = s.gain_crossover_hz
            level = float(np.interp(np.log(f), np.log(hz), loop_phase))
            phase_ax.annotate("", xy=(f, -180.0), xytext=(f, level),
                              arrowprops={"arrowstyle": "<->", "color": "C2"})
            phase_ax.text(f * 1.1, (level - 180.0) / 2, f"PM {s.phase_margin_deg:.1f} deg\nat {f:.3g} Hz",
                          color="C2", fontsize=8)
            mag_ax.axvline(f, color="C2", lw=0.6, ls=":")
    mag_ax.set_ylabel("magnitude (dB re 1)")
    phase_ax.set_ylabel("phase (deg)")
    phase_ax.set_xlabel("frequency (Hz)")
    low = min(-200.0, float(np.nanmin(phase_ax.get_ylim())))
    phase_ax.set_ylim(max(low, -720.0), 45.0)
    phase_ax.yaxis.set_major_locator(_multiple(90.0))
    mag_ax.set_ylim(max(mag_ax.get_ylim()[0], -120.0), mag_ax.get_ylim()[1])
    for ax in (mag_ax, phase_ax):
        ax.grid(True, which="both", alpha=0.3)
        _plain_ticks(ax.xaxis)
    mag_ax.legend(fontsize=8, loc="lower left")
    mag_ax.set_title(f"Bode: gain margin {_fmt(s.gain_margin_db)} dB, phase margin {_fmt(s.phase_margin_deg)} "
                     f"deg, bandwidth {_fmt(s.bandwidth_hz)} Hz", fontsize=10)
    fig.tight_layout()
    return fig


def _multiple(step: float):
    from matplotlib.ticker import MultipleLocator

    return MultipleLocator(step)


def pole_map_figure(point: PointAnalysis):
    """Closed-loop poles and zeros (python-control's `pole_zero_map`) in Hz (s / 2 pi), on symmetric-log axes
    with one labelled tick per decade; the hydraulic pole pair (omega_h, zeta_h) is ringed."""
    fig, axes = _figure(1, 1, (7.0, 5.0))
    ax = axes[0, 0]
    from workbench.linear.analysis import balanced

    pz = ct.pole_zero_map(balanced(point.systems["closed_loop"]))
    poles, zeros = np.asarray(pz.poles) / (2 * math.pi), np.asarray(pz.zeros) / (2 * math.pi)
    ax.scatter(poles.real, poles.imag, marker="x", label="poles")
    ax.scatter(zeros.real, zeros.imag, marker="o", facecolors="none", edgecolors="C1", label="zeros")
    s = point.summary
    fh = s.omega_h / (2 * math.pi)
    pair = fh * complex(-s.zeta_h, math.sqrt(max(1 - s.zeta_h**2, 0.0)))
    ax.scatter([pair.real, pair.real], [pair.imag, -pair.imag], s=160, facecolors="none", edgecolors="C3",
               label=f"hydraulic pair: {fh:.3g} Hz, damping {s.zeta_h:.3g}")
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_yscale("symlog", linthresh=1.0)
    _decade_ticks(ax.xaxis, poles.real, zeros.real)
    _decade_ticks(ax.yaxis, poles.imag, zeros.imag)
    ax.tick_params(axis="x", labelrotation=45, labelsize=8)
    ax.tick_params(axis="y", labelsize=8)
    ax.set_xlabel("real part / 2 pi (Hz)")
    ax.set_ylabel("imaginary part / 2 pi (Hz)")
    ax.axvline(0.0, color="k", lw=0.5)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("closed loop, command to rod position", fontsize=10)
    fig.tight_layout()
    return fig


def _decade_ticks(axis, *values: np.ndarray) -> None:
    """Ticks at 0 and at ±10^k for the decades the values span, labelled '-1k', '10', '100k' (no overlap)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    v = np.concatenate([np.abs(np.ravel(x)) for x in values]) if values else np.array([1.0])
    v = v[np.isfinite(v) & (v > 0)]
    top = int(math.ceil(math.log10(v.max()))) if v.size else 1
    decades = [10.0**k for k in range(0, max(top, 1) + 1)]
    step = 2 if len(decades) > 5 else 1  # at most ~6 labels a side
    shown = decades[::step]
    axis.set_major_locator(FixedLocator(sorted([-d for d in shown] + [0.0] + shown)))
    axis.set_minor_locator(NullLocator())

    def label(x: float, _pos: int) -> str:
        if x == 0:
            return "0"
        mag = abs(x)
        text = f"{mag / 1e3:g}k" if mag >= 1e3 else f"{mag:g}"
        return ("−" if x < 0 else "") + text

    axis.set_major_formatter(FuncFormatter(label))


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
    """Pressure gains, the leakage feature, the hydraulic mode and the margins along a sweep: every panel with
    labelled axes (quantity and unit) and linear axes with enough ticks to read a value off."""
    from matplotlib.ticker import MaxNLocator

    fig, axes = _figure(2, 2, (9.0, 7.0))
    x = np.asarray(values, float)
    s = [p.summary for p in points]
    ax = axes[0, 0]
    ax.plot(x, [v.Kp_system * 1e-8 for v in s], "o-", label="system, rod blocked")
    ax.plot(x, [v.Kp * 1e-8 for v in s], "s--", label="valve Kq/Kc")
    ax.set_ylabel("pressure gain (bar/mm)")
    ax.legend(fontsize=8)
    axes[0, 1].plot(x, [v.leak_feature * 1e11 for v in s], "o-")  # m/Pa -> um/bar
    axes[0, 1].set_ylabel("leakage feature, RMS spool / RMS dp (um/bar)")
    axes[1, 0].plot(x, [v.omega_h / (2 * math.pi) for v in s], "o-", label="hydraulic mode f_h")
    axes[1, 0].plot(x, [v.bandwidth_hz or np.nan for v in s], "s--", label="closed-loop bandwidth")
    axes[1, 0].set_ylabel("frequency (Hz)")
    axes[1, 0].legend(fontsize=8)
    ax = axes[1, 1]
    ax.plot(x, [_finite(v.phase_margin_deg) for v in s], "o-", color="C0", label="phase margin (deg)")
    ax.set_ylabel("phase margin (deg)", color="C0")
    twin = ax.twinx()
    twin.plot(x, [_finite(v.gain_margin_db) for v in s], "s--", color="C1", label="gain margin (dB)")
    twin.set_ylabel("gain margin (dB)", color="C1")
    twin.yaxis.set_major_locator(MaxNLocator(6))
    for ax in axes.ravel():
        ax.set_xlabel(label)
        ax.grid(True, alpha=0.3)
        ax.xaxis.set_major_locator(MaxNLocator(7))
        ax.yaxis.set_major_locator(MaxNLocator(6))
        ax.ticklabel_format(axis="y", style="plain", useOffset=False)
    fig.tight_layout()
    return fig


def _finite(value: float | None) -> float:
    return float(value) if value is not None and math.isfinite(value) else np.nan


def _plain_ticks(*axes) -> None:
    """Plain tick labels ('1e+03') instead of mathtext on log axes: several times faster to render."""
    from matplotlib.ticker import FuncFormatter

    formatter = FuncFormatter(lambda v, _: f"{v:g}")
    for axis in axes:
        axis.set_major_formatter(formatter)
        axis.set_minor_formatter(FuncFormatter(lambda v, _: ""))


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3g}"
