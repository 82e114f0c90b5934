"""Staged fitting, the way a test engineer calibrates an actuator on the bench.

1. **servo-valve**: the measured coil currents drive the valve model; fitted to the measured spool position.
2. **actuator**: the measured spool position (with supply, return and load) drives the actuator and leak path;
   fitted to the chamber pressures and rod position.
3. **closed loop**: the whole model driven by the command, supply, return and load; all parameters refined on
   all runs at once. This stage gives the final estimate and its covariance, with the accurate integrator.

Each stage fits short windows first and then extends them (a cold start on a long record falls into wrong
minima, DESIGN.md); the early passes may use the fixed-step engine, the last pass of the closed-loop stage always
uses the accurate one. A stage's sub-model is cut from the full model by `reduce_dae`, so the stages need no model
of their own: only which states the measured channels replace.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from identification.data import RunData, block_mean, require_channels
from identification.problem import Experiment, MultiExperimentProblem, ParameterSpace
from identification.simulator import IntegratorOptions, StageDAE, reduce_dae
from identification.solver import SolverResult, levenberg_marquardt


@dataclass(frozen=True)
class Stage:
    """One fitting stage: states replaced by channels, fitted outputs, window durations (s; None = whole run)."""

    name: str
    forced: Mapping[str, str]
    outputs: tuple[str, ...]
    windows: tuple[float | None, ...] = (None,)
    method: str = "fixed"  # engine of all passes but the accurate final one
    final_method: str | None = None  # engine of the last pass (None: same as `method`)
    strict: bool = True  # a pass that does not converge raises (False: keep its best iterate and go on)


@dataclass(frozen=True)
class StageReport:
    name: str
    parameters: tuple[str, ...]
    runs: tuple[str, ...]
    passes: tuple[dict, ...]
    channel_rms: dict[str, float]


def state_channels(model) -> dict[str, str]:
    """States that an output reads directly (output expression == the state): state name -> channel name."""
    out = {}
    for k, oname in enumerate(model.output_names):
        for i, sname in enumerate(model.state_names):
            if ca.is_equal(model.y[k], model.x[i], 2):
                out.setdefault(sname, oname)
    return out


def default_stages(model, windows: Sequence[float | None] = (1.0, None)) -> list[Stage]:
    """The three stages for a model whose outputs include the bench channels.

    The forced states are found from the outputs that read a state directly: the coil-current states for the
    servo-valve stage, the spool-position state for the actuator stage.
    """
    reads = state_channels(model)
    by_channel: dict[str, list[str]] = {}
    for s, ch in reads.items():
        by_channel.setdefault(ch, []).append(s)
    coil = {s: ch for ch in ("coil_current_1", "coil_current_2") for s in by_channel.get(ch, [])}
    spool = {s: "spool_position" for s in by_channel.get("spool_position", [])}
    outs = set(model.output_names)
    w = tuple(windows)
    # the open-loop sub-models only start the fit: the rod position integrates any flow error, so a driven
    # actuator drifts over a long record; they see the short windows, the closed loop all of them
    short = tuple(x for x in w if x is not None) or w
    stages = []
    if coil and "spool_position" in outs:
        stages.append(Stage("servo-valve", coil, ("spool_position",), short, strict=False))
    act = tuple(o for o in ("p1", "p2", "rod_position") if o in outs)
    if spool and act:
        stages.append(Stage("actuator", spool, act, short, strict=False))
    closed = tuple(o for o in ("rod_position", "delta_p", "spool_position", "coil_current_1") if o in outs)
    stages.append(Stage("closed-loop", {}, closed, w, final_method="idas"))
    return stages


@dataclass
class StageContext:
    """What every stage needs from the calibration: the model, its table and the run preparation."""

    model: object
    base_params: np.ndarray
    initial_state: Callable[[np.ndarray, RunData, StageDAE], np.ndarray]
    rate: float | None
    start: float
    threads: int = 1
    offsets: bool = True
    map_prior: bool = False
    options: IntegratorOptions = field(default_factory=IntegratorOptions)
    x_scale: Callable[[StageDAE], np.ndarray] | None = None
    max_iter: int = 40
    substeps: int = 1  # fixed-step engine: implicit trapezoid steps per input sample interval
    log: Callable[[str], None] | None = None


def _experiments(dae: StageDAE, runs: Sequence[RunData], ctx: StageContext, duration: float | None):
    exps = []
    for run in runs:
        part = run.window(ctx.start, duration)
        k = part.factor(ctx.rate)
        n = (len(part.time) // k) * k
        U = part.matrix(dae.input_names)[:n]
        Y = block_mean(part.matrix(dae.output_names)[:n], k)
        exps.append(Experiment(part, U, Y, (lambda p, part=part: ctx.initial_state(p, part, dae)), k))
    return exps


def fit_stage(
    stage: Stage, runs: Sequence[RunData], space: ParameterSpace, delta: np.ndarray, ctx: StageContext
) -> tuple[np.ndarray, SolverResult | None, MultiExperimentProblem | None, StageReport | None]:
    """Fit the parameters of `space` that the stage's sub-model depends on; returns the updated `delta` (all of
    `space`), the last solver result and problem (for the covariance) and a report. A stage that depends on none
    of the parameters is skipped (returns None for the rest)."""
    dae = reduce_dae(ctx.model, stage.forced, stage.outputs)
    require_channels(runs, list(dae.input_names) + list(dae.output_names), stage.name)
    used = set(dae.used_parameters())
    names = [n for n, i in zip(space.names, space.index, strict=True) if i in used]
    if not names:
        return delta, None, None, None
    sub = space.subset(names)
    pos = [space.names.index(n) for n in names]
    base = ctx.base_params.copy()
    base[list(space.index)] = space.to_si(delta)
    d = delta[pos].copy()
    scales = None
    offsets_si = None
    passes = []
    result = problem = None
    for k, duration in enumerate(stage.windows):
        last = k == len(stage.windows) - 1
        method = (stage.final_method or stage.method) if last else stage.method
        exps = _experiments(dae, runs, ctx, duration)
        if scales is None:
            # first guess of the residual scale per channel: 2 % of its spread over all runs
            scales = np.array([0.02 * np.std(np.concatenate([e.Y[:, c] for e in exps])) + 1e-300
                               for c in range(len(dae.output_names))])
        for reweight in range(2 if last else 1):
            problem = MultiExperimentProblem(
                dae, exps, sub, base, method=method, offsets=ctx.offsets, map_prior=ctx.map_prior,
                scales=scales, threads=ctx.threads, options=ctx.options,
                x_scale=ctx.x_scale(dae) if ctx.x_scale else None, substeps=ctx.substeps,
            )
            w0 = problem.initial_guess(d)
            if offsets_si is not None and ctx.offsets:
                w0[problem.n_params:] = (offsets_si / scales).ravel()
            lo, hi = problem.bounds()
            result = levenberg_marquardt(problem.residuals, w0, lo, hi, max_iter=ctx.max_iter,
                                         names=sub.names, raise_on_failure=stage.strict)
            d = result.x[: problem.n_params]
            offsets_si = problem.offset_values(result.x)
            rms = problem.channel_rms(result.residuals[: problem.n_data])
            passes.append({"window_s": duration, "method": method, "reweight": reweight,
                           "cost": result.cost, "iterations": result.iterations, "status": result.status})
            if ctx.log:
                shown = ", ".join(f"{n}={v:+.2f}" for n, v in zip(sub.names, d, strict=True))
                ctx.log(f"{stage.name}: window {duration or 'all'} s, {method}, pass {reweight}: "
                        f"{result.status} after {result.iterations} iterations, cost {result.cost:.6g}; "
                        f"tolerances from nominal: {shown}")
            # residual scale per channel from this fit (iteratively reweighted least squares)
            scales = np.maximum(rms, 1e-300)
    out = delta.copy()
    out[pos] = d
    report = StageReport(stage.name, sub.names, tuple(r.name for r in runs), tuple(passes),
                         dict(zip(dae.output_names, problem.channel_rms(result.residuals[: problem.n_data])
                                  .tolist(), strict=True)))
    return out, result, problem, report
