"""Validation on held-out runs: closed-loop simulation with the calibrated parameters, fit per channel.

The fit is MATLAB's `compare` NRMSE fit, `100 * (1 - ||y - yhat|| / ||y - mean(y)||)` (100 % = perfect, 0 % = no
better than the mean, negative = worse), plus the residual autocorrelation (whiteness) and overlay plots.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bench_data.channels import CHANNELS
from bench_data.errors import ComputationError
from identification.data import RunData, require_channels
from identification.problem import filter_and_average
from identification.simulator import IntegratorOptions, cached_simulator, consistent_alg, full_dae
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
    simulated: dict[str, np.ndarray]  # as the bench would have measured the model: sensor model applied


def channel_fits(sim: RunSimulation) -> list[ChannelFit]:
    fits = []
    for c, y in sim.measured.items():
        yhat = sim.simulated[c]
        e = y - yhat
        n = len(e)
        acf = residual_acf(e, min(n - 1, max(2, n // 5)))
        below = np.flatnonzero(np.abs(acf) < 2.0 / np.sqrt(n))
        fits.append(ChannelFit(sim.run, c, nrmse_fit(y, yhat), float(np.sqrt(np.mean(e**2))),
                               float(acf[1]), int(below[0]) if len(below) else len(acf)))
    return fits


def validate(
    model, runs: Sequence[RunData], params: np.ndarray, outputs: Sequence[str], ctx,
    sensor: dict[str, dict[str, dict[str, float]]] | None = None,
) -> tuple[list[ChannelFit], list[RunSimulation]]:
    """Closed-loop simulation of each held-out run (accurate integrator, from the same window start as the fit,
    whole run, at the run's own rate), the fitted sensor model applied (mean over the fit runs), and the fit
    per channel. Returns the fits and the simulations (for the overlay plots)."""
    from dataclasses import replace

    from identification.stages import experiments

    dae = full_dae(model, [o for o in outputs if o in model.output_names])
    require_channels(runs, [n for n in dae.input_names if n in CHANNELS] + list(dae.output_names), "validation")
    full = replace(ctx, rate=None)
    per_run = list((sensor or {}).values())

    def mean_of(c: str, key: str) -> float:
        return float(np.mean([s[c][key] for s in per_run if c in s] or [0.0]))

    gains = {c: mean_of(c, "gain") for c in dae.output_names}
    offs = {c: mean_of(c, "offset") for c in dae.output_names}
    sims = []
    for e in experiments(dae, runs, full, None):
        x0 = e.x0(params)
        z0 = consistent_alg(dae, x0, e.U[0], params, np.zeros(dae.nz))
        opts = ctx.options
        for attempt in range(3):
            sim = cached_simulator(dae, len(e.U), e.run.dt, [], method="idas", options=opts,
                                   x_scale=ctx.x_scale(dae) if ctx.x_scale else None, compile=ctx.compile)
            try:
                Y = filter_and_average(e.sos, 1, sim.simulate(x0, z0, params, e.U))[e.skip:]
                break
            except RuntimeError as err:  # IDAS error-test failures at tight tolerances: relax, as the fit does
                if attempt == 2:
                    raise ComputationError(f"{e.run.name}: validation simulation failed: "
                                           f"{str(err).splitlines()[-1]}") from err
                opts = IntegratorOptions(rtol=opts.rtol * 10, atol=opts.atol * 10,
                                         max_num_steps=opts.max_num_steps)
                if ctx.warn:
                    ctx.warn(f"{e.run.name}: validation simulation failed; retrying with rtol {opts.rtol:g}")
        sims.append(RunSimulation(
            e.run.name, e.run.time[e.skip:e.skip + len(e.Y)],
            {c: e.Y[:, k] for k, c in enumerate(dae.output_names)},
            {c: (1.0 + gains[c]) * Y[:, k] + offs[c] for k, c in enumerate(dae.output_names)},
        ))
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
