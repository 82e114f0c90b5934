"""`Calibrator`: the scikit-learn-shaped front of the identification.

>>> cal = Calibrator(params=["bulk_modulus", "leak_gap"], holdout=["run_100_60"]).fit(runs)
>>> cal.estimates_["bulk_modulus"], cal.confidence_intervals_["bulk_modulus"], cal.result_.to_dict()

`fit` runs the stages of `identification.stages` (servo-valve, actuator, closed loop), then the covariance and
identifiability analysis on the final closed-loop fit. A parameter that the runs cannot determine (its standard
deviation after the fit exceeds `fix_threshold` production tolerances) is fixed at nominal, the others refitted,
and it is reported non-identifiable with its tolerance interval, so no spurious value is reported for it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from bench_data.errors import BadInputError
from identification.data import RunData, check_same_unit
from identification.params import table_arrays, with_array
from identification.problem import ParameterSpace, parameter_space
from identification.simulator import IntegratorOptions, Simulator, StageDAE, consistent_alg
from identification.stages import Stage, StageContext, StageReport, default_stages, fit_stage, state_channels
from identification.uncertainty import Z95, Uncertainty, analyse
from identification.validation import ChannelFit, RunSimulation, validate


@dataclass(frozen=True)
class ParameterEstimate:
    name: str
    unit: str
    estimate: float  # SI
    std: float | None
    ci95_low: float
    ci95_high: float
    identifiable: bool
    nominal: float
    sigma: float
    fixed: bool  # fixed at nominal because the runs could not determine it


@dataclass(frozen=True)
class CalibrationResult:
    unit: str | None
    parameters: tuple[ParameterEstimate, ...]
    correlation: tuple[tuple[float, ...], ...]  # over the estimated (not fixed) parameters, in their order
    correlation_names: tuple[str, ...]
    rank: int
    condition: float
    hac_lag: int
    fit_runs: tuple[str, ...]
    holdout_runs: tuple[str, ...]
    stages: tuple[StageReport, ...]
    validation: tuple[ChannelFit, ...]
    settings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        from workbench.results import to_jsonable

        return to_jsonable(asdict(self))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)


def _model_and_table(model, table):
    if model is None:
        from workbench.model import ModelConfig, build_model

        model = build_model(ModelConfig())
    if table is None:
        table = getattr(model, "parameters", None)
        if table is None:
            from workbench.model import ParameterSet

            table = ParameterSet.nominal()
    return model, table


def default_parameters(model) -> tuple[str, ...]:
    """The documented default estimated set of a model (`identification.defaults`)."""
    from identification.defaults import default_parameters as dp

    return dp(model)


class Calibrator:
    """Multi-experiment grey-box calibration of the model's unit parameters against bench runs."""

    def __init__(
        self,
        params: Sequence[str] | None = None,
        holdout: Sequence[str] = (),
        map_prior: bool = False,
        model: Any = None,
        table: Any = None,
        offsets: bool = True,
        rate: float | None = 200.0,
        start: float = 0.0,
        duration: float | None = None,
        windows: Sequence[float | None] = (1.0, None),
        stages: Sequence[str] | None = None,
        threads: int = 1,
        rtol: float = 1e-7,
        box: float = 4.0,
        fix_threshold: float = 1.0,
        sigma_ratio: float = 0.5,
        rel_ci: float = 0.02,
        max_iter: int = 40,
        log: Callable[[str], None] | None = None,
    ):
        self.params, self.holdout, self.map_prior = params, tuple(holdout), map_prior
        self.model, self.table, self.offsets = model, table, offsets
        self.rate, self.start, self.duration, self.windows = rate, start, duration, tuple(windows)
        self.stages, self.threads, self.rtol, self.box = stages, threads, rtol, box
        self.fix_threshold, self.sigma_ratio, self.rel_ci = fix_threshold, sigma_ratio, rel_ci
        self.max_iter, self.log = max_iter, log

    # --- helpers ---------------------------------------------------------------------------------------
    def _initial_state(self, model, table) -> Callable[[np.ndarray, RunData, StageDAE], np.ndarray]:
        reads = state_channels(model)

        def x0(p: np.ndarray, run: RunData, dae: StageDAE) -> np.ndarray:
            u0 = np.array([float(run.channels[n][0]) if run.has(n) else 0.0 for n in model.input_names])
            full = np.asarray(model.initial_state(with_array(table, p), u0), dtype=float).ravel()
            out = full[list(dae.state_index)]
            for k, s in enumerate(dae.state_names):
                ch = reads.get(s)
                if ch is not None and ch in dae.output_names and run.has(ch):
                    out[k] = float(run.channels[ch][0])  # a measured state starts where it was measured
            return out

        return x0

    def _x_scale(self, model) -> Callable[[StageDAE], np.ndarray]:
        scale = getattr(model, "state_scale", None)
        scale = scale() if callable(scale) else scale

        def f(dae: StageDAE) -> np.ndarray:
            if not scale:
                return np.ones(dae.nx)
            return np.array([float(scale.get(n, 1.0)) for n in dae.state_names])

        return f

    def _say(self, msg: str) -> None:
        self._log_lines.append(msg)
        if self.log:
            self.log(msg)

    # --- fit -------------------------------------------------------------------------------------------
    def fit(self, runs: Sequence[Any]) -> Calibrator:
        model, table = _model_and_table(self.model, self.table)
        self._log_lines: list[str] = []
        data = [r if isinstance(r, RunData) else RunData.from_bench_run(r) for r in runs]
        if not data:
            raise BadInputError("runs", "no runs given")
        names = [r.name for r in data]
        unknown = [h for h in self.holdout if h not in names]
        if unknown:
            raise BadInputError("--holdout", f"no run named {unknown[0]!r} among {', '.join(names)}")
        unit = check_same_unit(data)
        if self.duration is not None:
            data = [r.window(0.0, self.start + self.duration) for r in data]
        fit_runs = [r for r in data if r.name not in self.holdout]
        held = [r for r in data if r.name in self.holdout]
        if not fit_runs:
            raise BadInputError("--holdout", "every run is held out; nothing left to fit")
        pnames = tuple(self.params) if self.params else default_parameters(model)
        space = parameter_space(table, pnames, self.box)
        arr = table_arrays(table)
        base = arr.values.copy()
        opts = IntegratorOptions(rtol=self.rtol, atol=self.rtol * 0.1)
        ctx = StageContext(
            model=model, base_params=base, initial_state=self._initial_state(model, table), rate=self.rate,
            start=self.start, threads=self.threads, offsets=self.offsets, map_prior=self.map_prior,
            options=opts, x_scale=self._x_scale(model), max_iter=self.max_iter, log=self._say,
        )
        stages = default_stages(model, self.windows)
        if self.stages is not None:
            known = {s.name for s in stages}
            bad = [s for s in self.stages if s not in known]
            if bad:
                raise BadInputError("stages", f"unknown stage {bad[0]!r} (known: {', '.join(sorted(known))})")
            stages = [s for s in stages if s.name in self.stages or s.name == "closed-loop"]
        delta = np.zeros(len(space.names))
        reports: list[StageReport] = []
        for stage in stages[:-1]:
            delta, _, _, rep = fit_stage(stage, fit_runs, space, delta, ctx)
            if rep:
                reports.append(rep)
        final = stages[-1]
        fixed: list[str] = []
        while True:
            active = space.subset([n for n in space.names if n not in fixed])
            pos = [space.names.index(n) for n in active.names]
            d_act, result, problem, rep = fit_stage(final, fit_runs, active, delta[pos], ctx)
            delta[pos] = d_act
            unc = analyse(result.jacobian, result.residuals, problem.segments, problem.space,
                          result.x, n_prior_rows=problem.n_params if self.map_prior else 0,
                          sigma_ratio=self.sigma_ratio, rel_ci=self.rel_ci)
            worst = int(np.argmax(unc.std_tolerances))
            if unc.std_tolerances[worst] <= self.fix_threshold or len(active.names) == 1:
                break
            name = active.names[worst]
            self._say(f"{name}: std {unc.std_tolerances[worst]:.2f} tolerances after the fit; "
                      "not identifiable from these runs, fixed at nominal and the rest refitted")
            fixed.append(name)
            delta[space.names.index(name)] = 0.0
        reports.append(rep)
        self._store(model, table, space, delta, fixed, unc, active, problem, result)
        theta = base.copy()
        theta[list(space.index)] = space.to_si(delta)
        self.calibrated_table_ = with_array(table, theta)
        outputs = final.outputs
        fits, sims = ([], [])
        if held:
            fits, sims = validate(model, [r.window(self.start, None) for r in held], theta, outputs,
                                  ctx.initial_state, opts, ctx.x_scale)
        self.validation_, self.simulations_ = fits, sims
        corr = tuple(tuple(float(v) for v in row) for row in unc.correlation)
        self.result_ = CalibrationResult(
            unit=unit, parameters=tuple(self.parameters_), correlation=corr, correlation_names=active.names,
            rank=unc.rank, condition=unc.condition, hac_lag=unc.hac_lag,
            fit_runs=tuple(r.name for r in fit_runs), holdout_runs=tuple(r.name for r in held),
            stages=tuple(reports), validation=tuple(fits), settings=self._settings(pnames),
        )
        self.log_ = list(self._log_lines)
        return self

    def _store(self, model, table, space: ParameterSpace, delta, fixed, unc: Uncertainty, active, problem,
               result) -> None:
        arr = table_arrays(table)
        est: list[ParameterEstimate] = []
        for i, n in enumerate(space.names):
            nom, sig = float(space.nominal[i]), float(space.sigma[i])
            if n in fixed:
                est.append(ParameterEstimate(n, space.units[i], nom, None, nom - Z95 * sig, nom + Z95 * sig,
                                             False, nom, sig, True))
                continue
            k = active.names.index(n)
            est.append(ParameterEstimate(
                n, space.units[i], float(unc.estimate[k]), float(unc.std[k]), float(unc.ci95_low[k]),
                float(unc.ci95_high[k]), bool(unc.identifiable[k]), nom, sig, False,
            ))
        del arr
        self.parameters_ = est
        self.estimates_ = {e.name: e.estimate for e in est}
        self.confidence_intervals_ = {e.name: (e.ci95_low, e.ci95_high) for e in est}
        self.identifiable_ = {e.name: e.identifiable for e in est}
        self.covariance_ = unc.covariance
        self.covariance_names_ = active.names
        self.uncertainty_ = unc
        self.offsets_ = {
            exp.run.name: dict(zip(problem.dae.output_names, row.tolist(), strict=True))
            for exp, row in zip(problem.experiments, problem.offset_values(result.x), strict=True)
        }
        self.solver_result_ = result

    def _settings(self, pnames) -> dict[str, Any]:
        return {
            "params": list(pnames), "map_prior": self.map_prior, "offsets": self.offsets, "rate_hz": self.rate,
            "start_s": self.start, "duration_s": self.duration, "windows_s": list(self.windows),
            "rtol": self.rtol, "box_tolerances": self.box, "fix_threshold": self.fix_threshold,
            "sigma_ratio": self.sigma_ratio, "rel_ci": self.rel_ci, "threads": self.threads,
        }


__all__ = ["Calibrator", "CalibrationResult", "ParameterEstimate", "RunSimulation", "Simulator",
           "consistent_alg", "Stage"]
