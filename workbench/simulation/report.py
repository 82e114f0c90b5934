"""Headline numbers and the standard figure of one simulation (what `workbench simulate` writes)."""

from __future__ import annotations

from typing import Any

import numpy as np

from workbench.simulation.simulate import SimulationResult

_M3S_TO_LPM = 6e4  # m^3/s -> L/min


def _peak(result: SimulationResult, name: str, factor: float) -> float | None:
    if name not in result.outputs:
        return None
    return float(np.max(np.abs(result.outputs[name]))) * factor


def headline(result: SimulationResult) -> dict[str, Any]:
    """Headline numbers in engineering units (mm, bar, mA, L/min), with the solver's cost."""
    out = result.outputs
    summary: dict[str, Any] = {
        "integrator": result.method,
        "duration_s": result.duration,
        "samples": int(result.time.size),
        "wall_time_s": float(result.stats.get("wall_time_s", float("nan"))),
        "real_time_factor": result.real_time_factor,
    }
    if "rod_position" in out and "position_command" in out:
        err = out["position_command"] - out["rod_position"]
        summary["max_tracking_error_mm"] = float(np.max(np.abs(err))) * 1e3
        summary["rms_tracking_error_mm"] = float(np.sqrt(np.mean(err**2))) * 1e3
        summary["final_position_mm"] = float(out["rod_position"][-1]) * 1e3
    peaks = {
        "max_abs_rod_position_mm": ("rod_position", 1e3),
        "max_abs_spool_position_mm": ("spool_position", 1e3),
        "max_p1_bar": ("p1", 1e-5),
        "max_p2_bar": ("p2", 1e-5),
        "max_abs_delta_p_bar": ("delta_p", 1e-5),
        "max_abs_coil_current_1_mA": ("coil_current_1", 1e3),
        "max_abs_coil_current_2_mA": ("coil_current_2", 1e3),
        "max_abs_leak_flow_L_min": ("leak_flow", _M3S_TO_LPM),
        "max_abs_bypass_flow_L_min": ("bypass_flow", _M3S_TO_LPM),
    }
    for key, (name, factor) in peaks.items():
        value = _peak(result, name, factor)
        if value is not None:
            summary[key] = value
    if "leak_flow" in out:
        summary["mean_leak_flow_L_min"] = float(np.mean(out["leak_flow"])) * _M3S_TO_LPM
    return summary


#: Panels of the standard figure: title, engineering unit, factor from SI, channels.
_PANELS = (
    ("rod position", "mm", 1e3, ("position_command", "rod_position")),
    ("spool position", "mm", 1e3, ("spool_position",)),
    ("pressures", "bar", 1e-5, ("supply_pressure", "p1", "p2", "return_pressure")),
    ("coil currents", "mA", 1e3, ("coil_current_1", "coil_current_2")),
    ("leak flow", "L/min", _M3S_TO_LPM, ("leak_flow", "bypass_flow")),
)


def response_figure(result: SimulationResult, title: str = ""):
    """A multi-panel matplotlib figure: position/command, spool, pressures, currents, leak flow."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [p for p in _PANELS if any(ch in result.outputs for ch in p[3])]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 1.9 * len(panels) + 0.6), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, (name, unit, factor, channels) in zip(axes, panels, strict=True):
        for ch in channels:
            if ch in result.outputs:
                ax.plot(result.time, result.outputs[ch] * factor, lw=0.9, label=ch.replace("_", " "))
        ax.set_ylabel(f"{name}\n[{unit}]", fontsize=8)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=2)
        ax.tick_params(labelsize=7)
    axes[-1].set_xlabel("time [s]", fontsize=8)
    if title:
        axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    return fig
