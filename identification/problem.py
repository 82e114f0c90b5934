"""The multi-experiment least-squares problem.

All runs share the unit's parameters. They are estimated as scaled deviations `delta` from nominal,
`theta = nominal + sigma * delta` with `sigma` the production tolerance, and bounded to a box of `box` tolerances
(default 4, which holds a unit drawn from the tolerances with probability 0.99994 per parameter). Per-run sensor
offsets (one per fitted channel and run) are nuisance parameters, linear in the residual.

Residuals are `(y_measured - y_simulated - offset) / s_channel`, with `s_channel` a per-channel scale (the
residual RMS of the previous pass, so channels in Pa and in m weigh as their fit quality). With `map_prior=True`
the tolerances also act as a Gaussian prior, `delta ~ N(0, 1)`, appended as one residual row per parameter: the
posterior mode (maximum a-posteriori) instead of the maximum-likelihood estimate. The `Calibrator` uses it by
default (the Bayesian statement of docs/IDENTIFIABILITY.md): a direction the runs do not see stays at the prior
instead of wandering to the bounds, and the classification says so.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from bench_data.errors import BadInputError
from identification.data import RunData
from identification.simulator import IntegratorOptions, Simulator, StageDAE, cached_simulator, consistent_alg


@dataclass(frozen=True)
class ParameterSpace:
    """The estimated parameters: names, where they sit in the model's `p`, nominal and tolerance (SI)."""

    names: tuple[str, ...]
    index: tuple[int, ...]
    nominal: np.ndarray
    sigma: np.ndarray
    units: tuple[str, ...]
    lower: np.ndarray  # in delta units (tolerances from nominal)
    upper: np.ndarray

    def to_si(self, delta: np.ndarray) -> np.ndarray:
        return self.nominal + self.sigma * np.asarray(delta, dtype=float)

    def to_delta(self, theta: np.ndarray) -> np.ndarray:
        return (np.asarray(theta, dtype=float) - self.nominal) / self.sigma

    def subset(self, keep: Sequence[str]) -> ParameterSpace:
        pos = [self.names.index(n) for n in keep]
        return ParameterSpace(
            tuple(self.names[i] for i in pos), tuple(self.index[i] for i in pos), self.nominal[pos],
            self.sigma[pos], tuple(self.units[i] for i in pos), self.lower[pos], self.upper[pos],
        )


def parameter_space(table, names: Sequence[str], box: float = 4.0) -> ParameterSpace:
    """The `ParameterSpace` of `names` from a parameter table (see `identification.params`)."""
    from identification.params import table_arrays

    arr = table_arrays(table)
    index = []
    for n in names:
        if n not in arr.names:
            raise BadInputError("params", f"unknown parameter {n!r} (see the parameter table)")
        i = arr.names.index(n)
        if not arr.sigma[i] > 0:
            raise BadInputError("params", f"parameter {n!r} has no production tolerance; it cannot be estimated")
        index.append(i)
    idx = np.array(index, dtype=int)
    nom, sig = arr.nominal[idx], arr.sigma[idx]
    lo = np.maximum(-box, (arr.lower[idx] - nom) / sig)
    hi = np.minimum(box, (arr.upper[idx] - nom) / sig)
    return ParameterSpace(tuple(names), tuple(int(i) for i in idx), nom, sig,
                          tuple(arr.units[i] for i in idx), lo, hi)


@dataclass
class Experiment:
    """One run prepared for a stage: inputs at the run's rate, measured outputs as block means of `average`
    samples, its initial state, and the anti-alias filter the bench applied to the measured outputs."""

    run: RunData
    U: np.ndarray  # (n, nu) at the run's rate
    Y: np.ndarray  # (n // average, ny): block means of the measured outputs
    x0: Callable[[np.ndarray], np.ndarray]  # full parameter vector -> initial state of the stage DAE
    average: int = 1
    sos: np.ndarray | None = None  # second-order sections of the acquisition's anti-alias filter, or None
    skip: int = 0  # leading (averaged) samples simulated but not compared: the start-up transient


def _analog_antialias(run: RunData):
    """Zeros, poles and gain of the bench's analog anti-alias Butterworth (rad/s), from the run metadata
    (`anti_alias_order`, `anti_alias_cutoff` in Hz), or None when the metadata does not state one."""
    from scipy import signal

    order, cutoff = run.extra("anti_alias_order"), run.extra("anti_alias_cutoff")
    if not order or not cutoff or not 0 < float(cutoff) < 0.5 / run.dt:
        return None
    return signal.butter(int(order), 2.0 * np.pi * float(cutoff), btype="low", analog=True, output="zpk")


def acquisition_filter(run: RunData) -> np.ndarray | None:
    """The bench's analog anti-alias low-pass as second-order sections at the run's rate, or None.

    The filter on a rig is analog. It is discretised by the first-order hold, exact for signals linear between
    samples (as the simulator treats them), so its passband phase is the analog one. A digital Butterworth
    designed at the run's rate (bilinear with pre-warping) has the right -3 dB point but, at 500 Hz with a
    125 Hz cutoff, 0.5 ms less delay in the passband; on the bench sequence's 22 Hz pressure ringing that
    mismatch alone capped the delta_p fit of the true unit's parameters at 89-90 % (96 % with this one).
    """
    from scipy import signal

    zpk = _analog_antialias(run)
    if zpk is None:
        return None
    ss = signal.zpk2ss(*zpk)
    a, b, c, d, _ = signal.cont2discrete(ss, run.dt, method="foh")
    num, den = signal.ss2tf(a, b, c, d)
    return signal.tf2sos(np.ravel(num), den)


def acquisition_delay(run: RunData) -> float:
    """Low-frequency group delay (s) of the run's analog anti-alias filter, sum of -1/pole; 0 without one."""
    zpk = _analog_antialias(run)
    return 0.0 if zpk is None else float(np.real(np.sum(-1.0 / zpk[1])))


def undelayed(run: RunData, channels: Sequence[str]) -> RunData:
    """`run` with the measured ones among `channels` advanced by the anti-alias filter's delay.

    A measured channel that drives the model (load force, supply pressure, or the coil currents and spool
    position of the open-loop stages) reached the recorder through the analog filter, 3.3 ms late at 125 Hz
    (4th order). Fed as it is, the model would respond late while its outputs, filtered like the measurement,
    come out late a second time. In the filter's passband its delay is nearly constant, so an advance by the
    low-frequency group delay undoes it; the digital command needs none (`bench_data.channels`).
    """
    from dataclasses import replace

    from bench_data.channels import DIGITAL_CHANNELS

    delay = acquisition_delay(run)
    names = [c for c in channels if run.has(c) and c not in DIGITAL_CHANNELS]
    if delay == 0.0 or not names:
        return run
    t = np.asarray(run.time, dtype=float)
    moved = {c: np.interp(t + delay, t, np.asarray(run.channels[c], dtype=float)) for c in names}
    return replace(run, channels={**run.channels, **moved})


def filter_and_average(sos: np.ndarray | None, average: int, values: np.ndarray) -> np.ndarray:
    """What the acquisition does to a simulated signal: the anti-alias filter run causally from steady state
    (linear, so applied alike to outputs and to their parameter sensitivities), then block means."""
    from scipy import signal

    from identification.data import block_mean

    v = np.asarray(values, dtype=float)
    if sos is not None:
        zi = signal.sosfilt_zi(sos)
        zi = zi[:, :, None] * v[0][None, None, :] if v.ndim == 2 else zi * v[0]
        v, _ = signal.sosfilt(sos, v, axis=0, zi=zi)
    return block_mean(v, average) if average > 1 else v


@dataclass(frozen=True)
class Segment:
    """Rows of one (run, channel) time series inside the stacked residual vector."""

    run: int
    channel: int
    start: int
    stop: int


#: sensor nuisance models: "shared" = one offset per channel for all runs, and a gain for the channels in
#: `gain_channels` (the bench's sensor calibration errors are fixed for a campaign); "per-run" = one offset per
#: channel and run; "none"
NUISANCE_MODES = ("shared", "per-run", "none")

#: channels whose sensor gain is estimated by default: the rod LVDT, whose gain error shows directly against the
#: digital position command. A gain on the spool LVDT would be indistinguishable from the valve's flow gain
#: (the flow sees the true spool travel, the LVDT a scaled one), so it is left out.
GAIN_CHANNELS = ("rod_position",)


class MultiExperimentProblem:
    """Residuals and Jacobian of all experiments over w = [delta, sensor nuisances].

    The measured output model is `y = (1 + gain_c) * F(y_model) + offset_c` with F the acquisition (anti-alias
    filter, block mean); gains are dimensionless, offsets are stored in units of the channel's residual scale.
    """

    def __init__(
        self,
        dae: StageDAE,
        experiments: Sequence[Experiment],
        space: ParameterSpace,
        base_params: np.ndarray,
        method: str = "idas",
        nuisance: str = "shared",
        map_prior: bool = False,
        scales: np.ndarray | None = None,
        threads: int = 1,
        options: IntegratorOptions | None = None,
        x_scale: np.ndarray | None = None,
        substeps: int = 4,
        compile: bool = False,
        gain_channels: Sequence[str] = GAIN_CHANNELS,
        start_at: np.ndarray | None = None,
    ):
        if nuisance not in NUISANCE_MODES:
            raise BadInputError("nuisance", f"must be one of {', '.join(NUISANCE_MODES)}, got {nuisance!r}")
        self.dae, self.experiments, self.space = dae, list(experiments), space
        self.base = np.asarray(base_params, dtype=float).copy()
        self.method, self.nuisance, self.map_prior = method, nuisance, map_prior
        self.threads = max(1, int(threads))
        ny = len(dae.output_names)
        self.ny = ny
        self.gain_channels = tuple(c for c in dae.output_names if c in gain_channels)
        self._gain_idx = [dae.output_names.index(c) for c in self.gain_channels]
        self.scales = np.ones(ny) if scales is None else np.asarray(scales, dtype=float)
        self._sims: dict[int, Simulator] = {}
        dt = {round(e.run.dt, 12) for e in self.experiments}
        if len(dt) != 1:
            raise BadInputError(self.experiments[0].run.name, "runs of one fit must share one sample rate")
        self.dt = dt.pop()
        self._opts, self._x_scale, self._substeps, self._compile = options, x_scale, substeps, compile
        self.segments: list[Segment] = []
        row = 0
        for r, e in enumerate(self.experiments):
            n = len(e.Y)
            for c in range(ny):
                self.segments.append(Segment(r, c, row, row + n))
                row += n
        self.n_data = row
        # each run starts from the model's steady state for the parameters `start_at` (SI, the whole vector), or
        # for the parameters being evaluated when None. Held fixed during a solver pass, the start does not move
        # with the parameters, so the simulator's sensitivities (which start from a given state) are the exact
        # derivative of the residuals; recomputed at each pass's starting point, the start stays at equilibrium
        # (measured: Jacobian columns 13-16 % off for the under-lap and the seal gap with a moving start)
        self.start_at = None if start_at is None else np.asarray(start_at, dtype=float).copy()

    # --- layout of w -----------------------------------------------------------------------------------
    @property
    def n_params(self) -> int:
        return len(self.space.names)

    @property
    def n_nuisance(self) -> int:
        if self.nuisance == "shared":
            return len(self._gain_idx) + self.ny
        if self.nuisance == "per-run":
            return len(self.experiments) * self.ny
        return 0

    @property
    def size(self) -> int:
        return self.n_params + self.n_nuisance

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        inf = np.full(self.n_nuisance, np.inf)
        return np.concatenate([self.space.lower, -inf]), np.concatenate([self.space.upper, inf])

    def initial_guess(self, delta: np.ndarray | None = None) -> np.ndarray:
        d = np.zeros(self.n_params) if delta is None else np.asarray(delta, dtype=float)
        return np.concatenate([d, np.zeros(self.n_nuisance)])

    def full_params(self, delta: np.ndarray) -> np.ndarray:
        p = self.base.copy()
        p[list(self.space.index)] = self.space.to_si(delta)
        return p

    def sensor_model(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(gains (n_runs, ny), offsets in SI (n_runs, ny)) of the measured-output model at `w`."""
        nr = len(self.experiments)
        v = np.asarray(w[self.n_params:], dtype=float)
        if self.nuisance == "shared":
            ng = len(self._gain_idx)
            gains = np.zeros(self.ny)
            gains[self._gain_idx] = v[:ng]
            return np.tile(gains, (nr, 1)), np.tile(v[ng:] * self.scales, (nr, 1))
        if self.nuisance == "per-run":
            return np.zeros((nr, self.ny)), v.reshape(nr, self.ny) * self.scales
        return np.zeros((nr, self.ny)), np.zeros((nr, self.ny))

    def sensor_gain_columns(self, w: np.ndarray, sigma: dict[str, float]) -> tuple[np.ndarray, list[str]]:
        """Residual sensitivity (data rows) to a calibration gain error of each fitted channel that `sigma`
        names and the fit does not estimate, one column per 1-sigma gain error, for the consider covariance.

        A gain error scales the measured signal, so its column is `-(y - offset) / scale` on that channel's
        rows: the measurement stands in for the simulated output it matches (they differ by the residual).
        """
        gains, offsets = self.sensor_model(w)
        names = [c for c in self.dae.output_names if sigma.get(c, 0.0) > 0.0 and c not in self.gain_channels]
        cols = np.zeros((self.n_data, len(names)))
        for seg in self.segments:
            c = self.dae.output_names[seg.channel]
            if c in names:
                y = self.experiments[seg.run].Y[:, seg.channel]
                cols[seg.start:seg.stop, names.index(c)] = (
                    -sigma[c] * (y - offsets[seg.run, seg.channel]) / self.scales[seg.channel])
        return cols, names

    def nuisance_from(self, gains: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """The nuisance part of w for given gains and SI offsets (inverse of `sensor_model`, e.g. after the
        residual scales changed)."""
        if self.nuisance == "shared":
            return np.concatenate([gains[0][self._gain_idx], offsets[0] / self.scales])
        if self.nuisance == "per-run":
            return (offsets / self.scales).ravel()
        return np.zeros(0)

    # --- evaluation ------------------------------------------------------------------------------------
    def simulator(self, n: int) -> Simulator:
        if n not in self._sims:
            self._sims[n] = cached_simulator(
                self.dae, n, self.dt, self.space.index, method=self.method, options=self._opts,
                x_scale=self._x_scale, substeps=self._substeps, compile=self._compile,
            )
        return self._sims[n]

    def _start(self, e: Experiment, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x0 = e.x0(p if self.start_at is None else self.start_at)
        return x0, consistent_alg(self.dae, x0, e.U[0], p, np.zeros(self.dae.nz))

    def _one(self, e: Experiment, p: np.ndarray, start: tuple[np.ndarray, np.ndarray], jac: bool):
        sim = self.simulator(len(e.U))
        x0, z0 = start
        if jac:
            Y, J = sim.jacobian(x0, z0, p, e.U, self.space.sigma)
            n, k = len(e.U), J.shape[1]
            # rows of J are channel-major: (ny, n, k) -> filter along time per channel
            J3 = J.reshape(self.ny, n, k).transpose(1, 0, 2).reshape(n, self.ny * k)
            Jf = filter_and_average(e.sos, e.average, J3)
            m = Jf.shape[0]
            Jf = Jf.reshape(m, self.ny, k)[e.skip:].transpose(1, 0, 2).reshape(self.ny * (m - e.skip), k)
            return filter_and_average(e.sos, e.average, Y)[e.skip:], Jf
        return filter_and_average(e.sos, e.average, sim.simulate(x0, z0, p, e.U))[e.skip:], None

    def simulate_all(self, w: np.ndarray, jac: bool = False) -> list[tuple[np.ndarray, np.ndarray | None]]:
        p = self.full_params(w[: self.n_params])
        # initial states first, in this thread: the model's steady-state solver is one shared CasADi Function
        starts = [self._start(e, p) for e in self.experiments]
        for e in self.experiments:
            self.simulator(len(e.U))  # build each simulator once, before the threads share it
        if self.threads == 1 or len(self.experiments) == 1:
            return [self._one(e, p, s, jac) for e, s in zip(self.experiments, starts, strict=True)]
        # CasADi releases the GIL while integrating: threads give ~2x on 2 cores (DESIGN.md)
        with ThreadPoolExecutor(self.threads) as pool:
            return list(pool.map(lambda es: self._one(es[0], p, es[1], jac), zip(self.experiments, starts,
                                                                                 strict=True)))

    def residuals(self, w: np.ndarray, jac: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        sims = self.simulate_all(w, jac)
        gains, offsets = self.sensor_model(w)
        r = np.empty(self.n_data)
        J = np.zeros((self.n_data, self.size)) if jac else None
        np_ = self.n_params
        for seg in self.segments:
            e = self.experiments[seg.run]
            Ysim, Jsim = sims[seg.run]
            n = len(e.Y)
            s, c, rr = self.scales[seg.channel], seg.channel, seg.run
            yhat = Ysim[:, c]
            r[seg.start:seg.stop] = (e.Y[:, c] - (1.0 + gains[rr, c]) * yhat - offsets[rr, c]) / s
            if jac:
                rows = slice(seg.start, seg.stop)
                J[rows, :np_] = -(1.0 + gains[rr, c]) * Jsim[c * n:(c + 1) * n] / s
                if self.nuisance == "shared":
                    ng = len(self._gain_idx)
                    if c in self._gain_idx:
                        J[rows, np_ + self._gain_idx.index(c)] = -yhat / s
                    J[rows, np_ + ng + c] = -1.0
                elif self.nuisance == "per-run":
                    J[rows, np_ + rr * self.ny + c] = -1.0
        if self.map_prior:
            r = np.concatenate([r, w[:np_]])
            if jac:
                prior = np.zeros((np_, self.size))
                prior[:, :np_] = np.eye(np_)
                J = np.vstack([J, prior])
        return r, J

    def channel_rms(self, r: np.ndarray) -> np.ndarray:
        """Residual RMS per channel in SI units (over all runs)."""
        out = np.zeros(self.ny)
        for c in range(self.ny):
            parts = [r[s.start:s.stop] for s in self.segments if s.channel == c]
            out[c] = np.sqrt(np.mean(np.concatenate(parts) ** 2)) * self.scales[c]
        return out
