"""`Calibrator`: the scikit-learn-shaped front of the identification.

>>> cal = Calibrator(params=["bulk_modulus", "leak_gap"], holdout=["run_100_60"]).fit(runs)
>>> cal.estimates_["bulk_modulus"], cal.confidence_intervals_["bulk_modulus"], cal.result_.to_dict()

`fit` runs the stages of `identification.stages` (servo-valve, actuator, closed loop), then the covariance and
identifiability analysis on the final closed-loop fit. A parameter that the runs cannot determine (its standard
deviation exceeds `sigma_ratio` production tolerances, or its 95 % interval is wider than `rel_ci` of its value,
or it lies in a direction the runs do not see at all) is reported non-identifiable: no value is reported for it
(the calibrated table keeps the fitted value, which only matters in combination with the others). The intervals
of the identifiable ones are marginal over the others, non-identifiable ones included, so they stay honest.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from bench_data.channels import CHANNELS
from bench_data.errors import BadInputError
from identification.data import RunData, check_same_unit, require_channels
from identification.defaults import SENSOR_GAIN_SIGMA
from identification.params import table_arrays, with_array
from identification.problem import ParameterSpace, parameter_space
from identification.simulator import IntegratorOptions, Simulator, StageDAE, consistent_alg, reduce_dae
from identification.stages import Stage, StageContext, StageReport, default_stages, fit_stage, state_channels
from identification.uncertainty import Uncertainty, analyse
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
    tolerance_low: float  # the box the estimate is bounded to (nominal -/+ `box` tolerances, within bounds)
    tolerance_high: float


@dataclass(frozen=True)
class CalibrationResult:
    unit: str | None
    parameters: tuple[ParameterEstimate, ...]
    correlation: tuple[tuple[float, ...], ...]  # of the estimated parameters, in `correlation_names` order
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
        from bench_data.results import to_jsonable

        return to_jsonable(asdict(self))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)


def _model_and_table(model, table):
    if model is None:
        from workbench.model import ModelConfig, build_model

        # the bench configuration: EHSA A alone on the bench's equivalent mass, external load force
        model = build_model(ModelConfig(standby=False, load="bench"))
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
        nuisance: str = "shared",
        rate: float | None = 100.0,
        start: float | str = "auto",
        duration: float | None = None,
        windows: Sequence[float | None] = (2.5,),
        stages: Sequence[str] | None = None,
        threads: int = 1,
        rtol: float = 1e-7,
        box: float = 4.0,
        sigma_ratio: float = 0.5,
        rel_ci: float = 0.02,
        max_iter: int = 40,
        substeps: int = 4,
        compile: bool = True,
        accurate_steps: int = 1,
        burn_in: float = 0.5,
        consider: bool = True,
        sensor_gain_sigma: Mapping[str, float] | None = None,
        stagger: bool = True,
        log: Callable[[str], None] | None = None,
    ):
        self.burn_in, self.consider, self.stagger = burn_in, consider, stagger
        self.sensor_gain_sigma = SENSOR_GAIN_SIGMA if sensor_gain_sigma is None else dict(sensor_gain_sigma)
        self.params, self.holdout, self.map_prior = params, tuple(holdout), map_prior
        self.model, self.table, self.nuisance = model, table, nuisance
        self.substeps, self.compile, self.accurate_steps = substeps, compile, accurate_steps
        self.rate, self.start, self.duration, self.windows = rate, start, duration, tuple(windows)
        self.stages, self.threads, self.rtol, self.box = stages, threads, rtol, box
        self.sigma_ratio, self.rel_ci = sigma_ratio, rel_ci
        self.max_iter, self.log = max_iter, log

    # --- helpers ---------------------------------------------------------------------------------------
    def _initial_state(self, model, table) -> Callable[[np.ndarray, RunData, StageDAE], np.ndarray]:
        reads = state_channels(model)

        cache: dict[tuple, np.ndarray] = {}

        def x0(p: np.ndarray, run: RunData, dae: StageDAE) -> np.ndarray:
            key = (p.tobytes(), run.name, float(run.time[-1]), dae.state_index)
            if key not in cache:
                u0 = model_inputs(model, run, 0)
                state = model.initial_state(with_array(table, p), u0)
                full = np.asarray(state[0] if isinstance(state, tuple) else state, dtype=float).ravel()
                out = full[list(dae.state_index)]
                for k, s in enumerate(dae.state_names):
                    ch, gain = reads.get(s, (None, 1.0))
                    if ch is not None and ch in dae.output_names and run.has(ch):
                        out[k] = float(run.channels[ch][0]) / gain  # a measured state starts where measured
                cache[key] = out
            return cache[key]

        return x0

    def _x_scale(self, model) -> Callable[[StageDAE], np.ndarray]:
        scale = getattr(model, "state_scale", None)
        scale = scale() if callable(scale) else scale

        def f(dae: StageDAE) -> np.ndarray:
            if not scale:
                return np.ones(dae.nx)
            return np.array([float(scale.get(n, 1.0)) for n in dae.state_names])

        return f

    def _start(self, run: RunData) -> float:
        """Start of the fit window: "auto" = the hold at mechanical zero before the test sequence (the
        procedure's `phase_at_zero` in the run metadata, a steady state to start the simulation from), else 0."""
        base = float(run.extra("phase_at_zero", 0.0) or 0.0) if self.start == "auto" else float(self.start)
        return base + getattr(self, "_stagger", {}).get(run.name, 0.0)

    def _start_of(self, name: str) -> float:
        return self._stagger.get(name, 0.0)

    def _set_stagger(self, fit_runs: Sequence[RunData]) -> None:
        """Staggered windows: with `stagger`, the k-th fitted run's window starts k windows later (cyclically,
        as far as the records allow), so that runs which repeat one test sequence together cover all of it at
        the cost of one window each. Held-out runs are validated from the common start."""
        self._stagger: dict[str, float] = {}
        if not self.stagger or any(w is None for w in self.windows):
            return
        w = max(self.windows)
        room = min(r.duration for r in fit_runs) - max(self._start(r) for r in fit_runs) - w
        slots = max(1, int(room // w) + 1)
        self._stagger = {r.name: (k % slots) * w for k, r in enumerate(fit_runs)}

    def _say(self, msg: str) -> None:
        self._log_lines.append(msg)
        if self.log:
            self.log(msg)

    # --- checks ----------------------------------------------------------------------------------------
    def check(self, runs: Sequence[Any]) -> None:
        """Every input error (no runs, mixed units, unknown parameter or held-out run, missing channel), raised
        as `BadInputError` before anything is computed."""
        model, table = _model_and_table(self.model, self.table)
        data = self._data(runs)
        self._held_names(data)
        check_same_unit(data)
        parameter_space(table, tuple(self.params) if self.params else default_parameters(model), self.box)
        for stage in self._stages(model):
            dae = reduce_dae(model, stage.forced, stage.outputs)
            require_channels(data, [n for n in dae.input_names if n in CHANNELS] + list(dae.output_names),
                             stage.name)

    def _held_names(self, data: Sequence[RunData]) -> set[str]:
        """Names of the held-out runs; a run may be named by its test id or its file name (with or without
        the extension)."""
        aliases: dict[str, str] = {}
        for r in data:
            src = str(r.metadata.get("source_file") or "")
            for a in (r.name, src, src.rsplit(".", 1)[0]):
                if a:
                    aliases.setdefault(a, r.name)
        unknown = [h for h in self.holdout if h not in aliases]
        if unknown:
            known = ", ".join(r.name for r in data)
            raise BadInputError("--holdout", f"no run named {unknown[0]!r} among {known}")
        return {aliases[h] for h in self.holdout}

    def _data(self, runs: Sequence[Any]) -> list[RunData]:
        data = [r if isinstance(r, RunData) else RunData.from_bench_run(r) for r in runs]
        if not data:
            raise BadInputError("runs", "no runs given")
        return data

    def _stages(self, model) -> list[Stage]:
        stages = default_stages(model, self.windows)
        if self.stages is not None:
            known = {s.name for s in stages}
            bad = [s for s in self.stages if s not in known]
            if bad:
                raise BadInputError("stages", f"unknown stage {bad[0]!r} (known: {', '.join(sorted(known))})")
            stages = [s for s in stages if s.name in self.stages or s.name == "closed-loop"]
        return stages

    # --- fit -------------------------------------------------------------------------------------------
    def fit(self, runs: Sequence[Any]) -> Calibrator:
        model, table = _model_and_table(self.model, self.table)
        self._log_lines: list[str] = []
        self.check(runs)
        data = self._data(runs)
        unit = check_same_unit(data)
        if self.duration is not None:
            data = [r.window(0.0, self._start(r) + self.duration) for r in data]
        leak = [r for r in data if float(r.metadata.get("leakage_setting") or 0.0) > 0.0]
        self.excluded_ = {r.name: "injected leakage (restrictor opening unknown): analysed by the leakage step"
                          for r in leak}
        held_names = self._held_names(data)
        fit_runs = [r for r in data if r.name not in held_names and r.name not in self.excluded_]
        held = [r for r in data if r.name in held_names and r.name not in self.excluded_]
        self.held_leakage_ = [r for r in leak if r.name in held_names]
        self.leakage_runs_ = leak
        if not fit_runs:
            raise BadInputError("--holdout", "every run is held out or excluded; nothing left to fit")
        self._stagger = {}
        self._set_stagger(fit_runs)
        pnames = tuple(self.params) if self.params else default_parameters(model)
        space = parameter_space(table, pnames, self.box)
        arr = table_arrays(table)
        base = arr.values.copy()
        opts = IntegratorOptions(rtol=self.rtol, atol=self.rtol * 0.1)
        ctx = StageContext(
            model=model, base_params=base, initial_state=self._initial_state(model, table), rate=self.rate,
            start=self._start, threads=self.threads, nuisance=self.nuisance, map_prior=self.map_prior,
            options=opts, x_scale=self._x_scale(model), max_iter=self.max_iter, substeps=self.substeps,
            compile=self.compile, accurate_steps=self.accurate_steps, burn_in=self.burn_in, log=self._say,
        )
        self.context_ = ctx
        stages = self._stages(model)
        delta = np.zeros(len(space.names))
        reports: list[StageReport] = []
        for stage in stages[:-1]:
            delta, _, _, rep = fit_stage(stage, fit_runs, space, delta, ctx)
            if rep:
                reports.append(rep)
        final = stages[-1]
        delta, result, problem, rep = fit_stage(final, fit_runs, space, delta, ctx)
        reports.append(rep)
        consider = self._consider_jacobian(problem, result, table, space) if self.consider else None
        unc = analyse(result.jacobian, result.residuals, problem.segments, problem.space, result.x,
                      n_prior_rows=problem.n_params if self.map_prior else 0,
                      sigma_ratio=self.sigma_ratio, rel_ci=self.rel_ci, consider=consider)
        for n, ok, sd in zip(space.names, unc.identifiable, unc.std_tolerances, strict=True):
            if not ok:
                self._say(f"{n}: not identifiable from these runs (std {sd:.3g} production tolerances)")
        self._store(space, unc, problem, result)
        theta = base.copy()
        theta[list(space.index)] = space.to_si(delta)
        self.calibrated_table_ = with_array(table, theta)
        outputs = final.outputs
        fits, sims = ([], [])
        if held:
            fits, sims = validate(model, held, theta, outputs, ctx, self.sensor_)
        self.validation_, self.simulations_ = fits, sims
        corr = tuple(tuple(float(v) for v in row) for row in unc.correlation)
        self.result_ = CalibrationResult(
            unit=unit, parameters=tuple(self.parameters_), correlation=corr, correlation_names=space.names,
            rank=unc.rank, condition=unc.condition, hac_lag=unc.hac_lag,
            fit_runs=tuple(r.name for r in fit_runs), holdout_runs=tuple(r.name for r in held),
            stages=tuple(reports), validation=tuple(fits), settings=self._settings(pnames),
        )
        self.log_ = list(self._log_lines)
        self.model_, self.theta_ = model, theta
        return self

    def leakage(self, runs: Sequence[Any]) -> list:
        """Leak-path coefficient and 270 bar flow of each injected-leakage run, with the calibrated unit."""
        from identification.leakage import estimate_leakage

        data = [r for r in self._data(runs) if float(r.metadata.get("leakage_setting") or 0.0) > 0.0]
        if not data:
            return []
        rho, internal = _leak_references(self.model_, self.calibrated_table_, data[0])
        found = estimate_leakage(data, self.context_, self.theta_, rho, internal, self.windows)
        held = {r.name for r in self.held_leakage_}
        for run, est in zip(data, found, strict=True):
            if run.name in held:
                self._validate_leakage_run(run, est.leak_coefficient)
        return found

    def _validate_leakage_run(self, run: RunData, cd_area: float) -> None:
        """A held-out injected-leakage run, simulated with its estimated by-pass coefficient."""
        from dataclasses import replace

        from identification.leakage import COEFFICIENT, with_unit_restrictor

        theta = self.theta_.copy()
        theta[list(self.model_.param_names).index(COEFFICIENT)] = cd_area
        outputs = self._stages(self.model_)[-1].outputs
        fits, sims = validate(self.model_, [with_unit_restrictor(run)], theta, outputs, self.context_,
                              self.sensor_)
        self.validation_ = list(self.validation_) + fits
        self.simulations_ = list(self.simulations_) + sims
        self.result_ = replace(self.result_, validation=tuple(self.validation_),
                               holdout_runs=self.result_.holdout_runs + (run.name,))

    def _consider_jacobian(self, problem, result, table, space: ParameterSpace) -> np.ndarray | None:
        """Residual Jacobian at the optimum with respect to every toleranced parameter the stage depends on but
        that is not estimated (one column per tolerance), for the consider covariance."""
        from identification.problem import MultiExperimentProblem

        arr = table_arrays(table)
        used = set(problem.dae.used_parameters())
        names = [n for i, n in enumerate(arr.names) if i in used and arr.sigma[i] > 0 and n not in space.names]
        if not names:
            return None
        cspace = parameter_space(table, names, self.box)
        base = problem.full_params(result.x[: problem.n_params])
        cprob = MultiExperimentProblem(
            problem.dae, problem.experiments, cspace, base, method="fixed", nuisance=problem.nuisance,
            scales=problem.scales, threads=self.threads, substeps=self.substeps, compile=self.compile,
            start_at=problem.start_at,
        )
        w = cprob.initial_guess(cspace.to_delta(base[list(cspace.index)]))
        w[cprob.n_params:] = result.x[problem.n_params:problem.size]
        _, Jc = cprob.residuals(w, True)
        gains, gain_names = problem.sensor_gain_columns(result.x, dict(self.sensor_gain_sigma))
        self._say(f"consider covariance: {len(names)} toleranced parameters held at their values, and the "
                  f"calibration gain errors of {', '.join(gain_names) or 'no channel'}")
        self.considered_ = tuple(names) + tuple(f"gain:{c}" for c in gain_names)
        return np.hstack([Jc[: problem.n_data, : cprob.n_params], gains])

    def _store(self, space: ParameterSpace, unc: Uncertainty, problem, result) -> None:
        est: list[ParameterEstimate] = []
        for i, n in enumerate(space.names):
            est.append(ParameterEstimate(
                n, space.units[i], float(unc.estimate[i]), float(unc.std[i]), float(unc.ci95_low[i]),
                float(unc.ci95_high[i]), bool(unc.identifiable[i]), float(space.nominal[i]),
                float(space.sigma[i]), float(space.nominal[i] + space.lower[i] * space.sigma[i]),
                float(space.nominal[i] + space.upper[i] * space.sigma[i]),
            ))
        self.parameters_ = est
        self.estimates_ = {e.name: e.estimate for e in est}
        self.confidence_intervals_ = {e.name: (e.ci95_low, e.ci95_high) for e in est}
        self.identifiable_ = {e.name: e.identifiable for e in est}
        self.covariance_ = unc.covariance
        self.uncertainty_ = unc
        gains, offsets = problem.sensor_model(result.x)
        names = problem.dae.output_names
        self.sensor_ = {
            exp.run.name: {c: {"gain": float(g), "offset": float(o)} for c, g, o in zip(names, gr, orow,
                                                                                        strict=True)}
            for exp, gr, orow in zip(problem.experiments, gains, offsets, strict=True)
        }
        self.solver_result_ = result
        self.problem_ = problem  # the least-squares problem of the final estimate (accurate integrator)

    def _settings(self, pnames) -> dict[str, Any]:
        return {
            "params": list(pnames), "map_prior": self.map_prior, "nuisance": self.nuisance, "rate_hz": self.rate,
            "start_s": self.start, "duration_s": self.duration, "windows_s": list(self.windows),
            "rtol": self.rtol, "box_tolerances": self.box,
            "sigma_ratio": self.sigma_ratio, "rel_ci": self.rel_ci, "threads": self.threads,
            "substeps": self.substeps, "accurate_steps": self.accurate_steps, "burn_in_s": self.burn_in,
            "consider_covariance": self.consider, "sensor_gain_sigma": dict(self.sensor_gain_sigma),
            "stagger": self.stagger,
            "window_offsets_s": {name: self._start_of(name) for name in sorted(self._stagger)},
        }


def _leak_references(model, table, run: RunData) -> tuple[float, float]:
    """Oil density (kg/m^3) at the run's mean temperature and the unit's own seal leakage at 270 bar (m^3/s)."""
    from identification.leakage import REFERENCE_DELTA_P

    temp = float(np.mean(run.channels["oil_temperature"])) if run.has("oil_temperature") else None
    names = list(model.output_names)
    try:
        from workbench.model import leakage as leak_model  # the model's own Eq. 5 solution

        P = dict(zip(table.names, table.values, strict=True))
        T = temp if temp is not None else P.get("oil_temperature_ref", 313.15)
        u = model.inputs(oil_temperature=T)
        x0, z0 = model.initial_state(table, u)
        rho = float(model.outputs(x0, z0, u, table)["oil_density"]) if "oil_density" in names else 845.0
        internal = float(leak_model.leak_flow(P["h_leak"], REFERENCE_DELTA_P, table, temperature=T))
    except (AttributeError, KeyError, TypeError):
        rho, internal = 845.0, float("nan")
    return rho, internal


def model_inputs(model, run: RunData, k: int | slice) -> np.ndarray:
    """The model's input vector(s) at sample(s) `k` of `run`: the run's channels where it has them, the model's
    defaults (`model.inputs()`: solenoid energised, restrictor closed, ...) for the others."""
    defaults = np.asarray(model.inputs(), dtype=float) if hasattr(model, "inputs") else np.zeros(
        len(model.input_names))
    return np.array([float(run.channels[n][k]) if run.has(n) else d
                     for n, d in zip(model.input_names, defaults, strict=True)])


__all__ = ["Calibrator", "CalibrationResult", "ParameterEstimate", "RunSimulation", "Simulator",
           "consistent_alg", "Stage"]
