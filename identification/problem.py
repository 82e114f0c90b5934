"""The multi-experiment least-squares problem.

All runs share the unit's parameters. They are estimated as scaled deviations `delta` from nominal,
`theta = nominal + sigma * delta` with `sigma` the production tolerance, and bounded to a box of `box` tolerances
(default 4, which holds a unit drawn from the tolerances with probability 0.99994 per parameter). Per-run sensor
offsets (one per fitted channel and run) are nuisance parameters, linear in the residual.

Residuals are `(y_measured - y_simulated - offset) / s_channel`, with `s_channel` a per-channel scale (the
residual RMS of the previous pass, so channels in Pa and in m weigh as their fit quality). With `map_prior=True`
the tolerances also act as a Gaussian prior, `delta ~ N(0, 1)`, appended as one residual row per parameter: the
maximum a-posteriori estimate instead of the maximum-likelihood one (off by default: it pulls weakly determined
parameters to nominal, which is what a test engineer does not want when asking what this unit is).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from bench_data.errors import BadInputError
from identification.data import RunData
from identification.simulator import IntegratorOptions, Simulator, StageDAE, consistent_alg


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
            raise BadInputError("--params", f"unknown parameter {n!r} (see the parameter table)")
        i = arr.names.index(n)
        if not arr.sigma[i] > 0:
            raise BadInputError("--params", f"parameter {n!r} has no production tolerance; it cannot be estimated")
        index.append(i)
    idx = np.array(index, dtype=int)
    nom, sig = arr.nominal[idx], arr.sigma[idx]
    lo = np.maximum(-box, (arr.lower[idx] - nom) / sig)
    hi = np.minimum(box, (arr.upper[idx] - nom) / sig)
    return ParameterSpace(tuple(names), tuple(int(i) for i in idx), nom, sig,
                          tuple(arr.units[i] for i in idx), lo, hi)


@dataclass
class Experiment:
    """One run prepared for a stage: inputs and measured outputs on the stage's grid, and its initial state."""

    run: RunData
    U: np.ndarray  # (n, nu) at the run's rate
    Y: np.ndarray  # (n // average, ny): block means of the measured outputs
    x0: Callable[[np.ndarray], np.ndarray]  # full parameter vector -> initial state of the stage DAE
    average: int = 1


@dataclass(frozen=True)
class Segment:
    """Rows of one (run, channel) time series inside the stacked residual vector."""

    run: int
    channel: int
    start: int
    stop: int


class MultiExperimentProblem:
    """Residuals and Jacobian of all experiments over w = [delta, offsets]."""

    def __init__(
        self,
        dae: StageDAE,
        experiments: Sequence[Experiment],
        space: ParameterSpace,
        base_params: np.ndarray,
        method: str = "idas",
        offsets: bool = True,
        map_prior: bool = False,
        scales: np.ndarray | None = None,
        threads: int = 1,
        options: IntegratorOptions | None = None,
        x_scale: np.ndarray | None = None,
        substeps: int = 4,
    ):
        self.dae, self.experiments, self.space = dae, list(experiments), space
        self.base = np.asarray(base_params, dtype=float).copy()
        self.method, self.offsets, self.map_prior = method, offsets, map_prior
        self.threads = max(1, int(threads))
        ny = len(dae.output_names)
        self.ny = ny
        self.scales = np.ones(ny) if scales is None else np.asarray(scales, dtype=float)
        self._sims: dict[tuple[int, int], Simulator] = {}
        dt = {round(e.run.dt, 12) for e in self.experiments}
        if len(dt) != 1:
            raise BadInputError(self.experiments[0].run.name, "runs of one fit must share one sample rate")
        self.dt = dt.pop()
        self._opts, self._x_scale, self._substeps = options, x_scale, substeps
        self.segments: list[Segment] = []
        row = 0
        for r, e in enumerate(self.experiments):
            n = len(e.Y)
            for c in range(ny):
                self.segments.append(Segment(r, c, row, row + n))
                row += n
        self.n_data = row

    # --- layout of w -----------------------------------------------------------------------------------
    @property
    def n_params(self) -> int:
        return len(self.space.names)

    @property
    def n_offsets(self) -> int:
        return len(self.experiments) * self.ny if self.offsets else 0

    @property
    def size(self) -> int:
        return self.n_params + self.n_offsets

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        inf = np.full(self.n_offsets, np.inf)
        return np.concatenate([self.space.lower, -inf]), np.concatenate([self.space.upper, inf])

    def initial_guess(self, delta: np.ndarray | None = None) -> np.ndarray:
        d = np.zeros(self.n_params) if delta is None else np.asarray(delta, dtype=float)
        return np.concatenate([d, np.zeros(self.n_offsets)])

    def full_params(self, delta: np.ndarray) -> np.ndarray:
        p = self.base.copy()
        p[list(self.space.index)] = self.space.to_si(delta)
        return p

    def offset_values(self, w: np.ndarray) -> np.ndarray:
        """Offsets (n_runs, ny) in SI units of each channel."""
        if not self.offsets:
            return np.zeros((len(self.experiments), self.ny))
        return w[self.n_params:].reshape(len(self.experiments), self.ny) * self.scales

    # --- evaluation ------------------------------------------------------------------------------------
    def simulator(self, n: int, average: int = 1) -> Simulator:
        if (n, average) not in self._sims:
            self._sims[n, average] = Simulator(
                self.dae, n, self.dt, self.space.index, method=self.method, options=self._opts,
                x_scale=self._x_scale, substeps=self._substeps, sens_scale=self.space.sigma, average=average,
            )
        return self._sims[n, average]

    def _one(self, e: Experiment, p: np.ndarray, jac: bool):
        sim = self.simulator(len(e.U), e.average)
        x0 = e.x0(p)
        z0 = consistent_alg(self.dae, x0, e.U[0], p, np.zeros(self.dae.nz))
        if jac:
            return sim.jacobian(x0, z0, p, e.U)
        return sim.simulate(x0, z0, p, e.U), None

    def simulate_all(self, w: np.ndarray, jac: bool = False) -> list[tuple[np.ndarray, np.ndarray | None]]:
        p = self.full_params(w[: self.n_params])
        if self.threads == 1 or len(self.experiments) == 1:
            return [self._one(e, p, jac) for e in self.experiments]
        # CasADi releases the GIL while integrating: threads give ~2x on 2 cores (DESIGN.md)
        with ThreadPoolExecutor(self.threads) as pool:
            return list(pool.map(lambda e: self._one(e, p, jac), self.experiments))

    def residuals(self, w: np.ndarray, jac: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        sims = self.simulate_all(w, jac)
        off = self.offset_values(w)
        r = np.empty(self.n_data)
        J = np.zeros((self.n_data, self.size)) if jac else None
        for seg in self.segments:
            e = self.experiments[seg.run]
            Ysim, Jsim = sims[seg.run]
            n = len(e.Y)
            s = self.scales[seg.channel]
            r[seg.start:seg.stop] = (e.Y[:, seg.channel] - Ysim[:, seg.channel] - off[seg.run, seg.channel]) / s
            if jac:
                J[seg.start:seg.stop, : self.n_params] = -Jsim[seg.channel * n:(seg.channel + 1) * n] / s
                if self.offsets:
                    J[seg.start:seg.stop, self.n_params + seg.run * self.ny + seg.channel] = -1.0
        if self.map_prior:
            r = np.concatenate([r, w[: self.n_params]])
            if jac:
                prior = np.zeros((self.n_params, self.size))
                prior[:, : self.n_params] = np.eye(self.n_params)
                J = np.vstack([J, prior])
        return r, J

    def channel_rms(self, r: np.ndarray) -> np.ndarray:
        """Residual RMS per channel in SI units (over all runs)."""
        out = np.zeros(self.ny)
        for c in range(self.ny):
            parts = [r[s.start:s.stop] for s in self.segments if s.channel == c]
            out[c] = np.sqrt(np.mean(np.concatenate(parts) ** 2)) * self.scales[c]
        return out
