"""Validation on held-out runs: closed-loop simulation with the calibrated parameters, fit per channel.

The fit is MATLAB's `compare` NRMSE fit, `100 * (1 - ||y - yhat|| / ||y - mean(y)||)` (100 % = perfect, 0 % = no
better than the mean, negative = worse), plus the residual autocorrelation (whiteness) and overlay plots.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from identification.data import RunData, require_channels
from identification.simulator import IntegratorOptions, Simulator, StageDAE, consistent_alg, full_dae
from identification.uncertainty import residual_acf


def nrmse_fit(y: np.ndarray, yhat: np.ndarray) -> float:
    """MATLAB `compare` fit in percent."""
    y, yhat = np.asarray(y, dtype=float), np.asarray(yhat, dtype=float)
    den = np.linalg.norm(y - np.mean(y))
    return float(100.0 * (1.0 - np.linalg.norm(y - yhat) / den)) if den > 0 else float("nan")


@dataclass(frozen=True)
class ChannelFit:
    run: str
    channel: str
    fit_percent: float
    rms: float  # SI
    acf_lag1: float  # residual autocorrelation at one sample
    acf_band: int  # lag (samples) where the residual autocorrelation first drops below 2/sqrt(n)


@dataclass(frozen=True)
class RunSimulation:
    run: str
    time: np.ndarray
    measured: dict[str, np.ndarray]
    simulated: dict[str, np.ndarray]


def simulate_run(
    model, dae: StageDAE, run: RunData, params: np.ndarray,
    initial_state: Callable[[np.ndarray, RunData, StageDAE], np.ndarray],
    options: IntegratorOptions | None = None, x_scale: np.ndarray | None = None,
) -> RunSimulation:
    """The closed-loop outputs of `dae` over the whole of `run` (accurate integrator)."""
    U = run.matrix(dae.input_names)
    sim = Simulator(dae, len(U), run.dt, [], method="idas", options=options, x_scale=x_scale)
    x0 = initial_state(params, run, dae)
    z0 = consistent_alg(dae, x0, U[0], params, np.zeros(dae.nz))
    Y = sim.simulate(x0, z0, params, U)
    return RunSimulation(
        run.name, run.time, {c: np.asarray(run.channels[c]) for c in dae.output_names},
        {c: Y[:, k] for k, c in enumerate(dae.output_names)},
    )


def channel_fits(sim: RunSimulation, offsets: dict[str, float] | None = None) -> list[ChannelFit]:
    fits = []
    for c, y in sim.measured.items():
        yhat = sim.simulated[c] + (offsets or {}).get(c, 0.0)
        e = y - yhat
        n = len(e)
        acf = residual_acf(e, min(n - 1, max(2, n // 5)))
        below = np.flatnonzero(np.abs(acf) < 2.0 / np.sqrt(n))
        fits.append(ChannelFit(sim.run, c, nrmse_fit(y, yhat), float(np.sqrt(np.mean(e**2))),
                               float(acf[1]), int(below[0]) if len(below) else len(acf)))
    return fits


def validate(
    model, runs: Sequence[RunData], params: np.ndarray, outputs: Sequence[str],
    initial_state: Callable[[np.ndarray, RunData, StageDAE], np.ndarray],
    options: IntegratorOptions | None = None, x_scale: Callable[[StageDAE], np.ndarray] | None = None,
) -> tuple[list[ChannelFit], list[RunSimulation]]:
    """Fit per held-out run and channel, and the simulations (for plots)."""
    dae = full_dae(model, [o for o in outputs if o in model.output_names])
    require_channels(runs, list(dae.input_names) + list(dae.output_names), "validation")
    sims = [simulate_run(model, dae, r, params, initial_state, options, x_scale(dae) if x_scale else None)
            for r in runs]
    return [f for s in sims for f in channel_fits(s)], sims


#: display unit and factor from SI for the overlay plots
_DISPLAY = {"rod_position": ("mm", 1e3), "spool_position": ("mm", 1e3), "delta_p": ("bar", 1e-5),
            "p1": ("bar", 1e-5), "p2": ("bar", 1e-5), "coil_current_1": ("mA", 1e3),
            "coil_current_2": ("mA", 1e3)}


def overlay_figure(sim: RunSimulation, fits: Sequence[ChannelFit]):
    """Measured vs simulated, one panel per channel, with the fit in the title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chans = list(sim.measured)
    fig, axes = plt.subplots(len(chans), 1, figsize=(8, 2.2 * len(chans)), sharex=True, squeeze=False)
    fit_of = {f.channel: f.fit_percent for f in fits if f.run == sim.run}
    for ax, c in zip(axes[:, 0], chans, strict=True):
        unit, k = _DISPLAY.get(c, ("SI", 1.0))
        ax.plot(sim.time, sim.measured[c] * k, lw=0.8, label="measured")
        ax.plot(sim.time, sim.simulated[c] * k, lw=0.8, ls="--", label="calibrated model")
        ax.set_ylabel(f"{c} [{unit}]")
        ax.set_title(f"{sim.run}: {c}, fit {fit_of.get(c, float('nan')):.1f} %", fontsize=9)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig
