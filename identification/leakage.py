"""Injected-leakage runs: the leak-path coefficient of the bench's by-pass restrictor, estimated from the unit's
signals with the calibrated model, and the leakage flow at 270 bar against the flowmeter.

The restrictor is a turbulent orifice between the chambers, `Q = Cd A sqrt(2 dp / rho)` (the model's `efflux`
with `restrictor_cd` and the `restrictor_area` input). Its coefficient `Cd A` (m^2) is estimated per run from the
closed-loop response (the servo-valve must feed the by-pass flow, which shows in spool position and pressure),
with the unit's calibrated parameters held: the model is run with `restrictor_area = 1 m^2` so that the estimated
`restrictor_cd` *is* `Cd A`. The flowmeter reading is used only as the starting guess; the comparison is against
the bench's steady flowmeter reading scaled to 270 bar (`leakage_at_270bar` in the run metadata).

A held-out injected-leakage run is truly held out: its signals are not fitted; its coefficient is predicted from
the flowmeter alone (the steady reading and pressure drop, `Cd A = Q / sqrt(2 dp / rho)`), and the validation
simulates the run with that prediction (`source = "flowmeter"`). Its 95 % interval is the flowmeter's: the
stated accuracy of a steady reading in the run metadata (`flowmeter_accuracy_of_reading` x reading +
`flowmeter_accuracy_floor`, taken as the 95 % band; the pressure drop's error, a fraction of a per mille, is
neglected); without those keys the interval is unknown (NaN).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from bench_data.errors import BadInputError
from identification.data import RunData
from identification.problem import ParameterSpace
from identification.stages import StageContext, default_stages, fit_stage
from identification.uncertainty import Z95, analyse

REFERENCE_DELTA_P = 270e5  # Pa: the pressure drop at which the seed quotes leakage (3.03 L/min at 270 bar)
COEFFICIENT = "restrictor_cd"  # estimated as Cd*A with a unit area input


@dataclass(frozen=True)
class LeakageEstimate:
    run: str
    leak_coefficient: float  # Cd*A of the by-pass path, m^2
    leak_coefficient_ci95: tuple[float, float]
    estimated_flow_270bar: float  # m^3/s through the by-pass at 270 bar (model, estimated coefficient)
    internal_flow_270bar: float  # m^3/s through the unit's own seal at 270 bar (calibrated h_leak)
    flowmeter: float | None  # m^3/s: the bench's steady reading scaled to 270 bar
    relative_error: float | None  # estimated / flowmeter - 1
    source: str = "fit"  # "fit": from the run's signals; "flowmeter": predicted from the flowmeter (held out)


def _orifice_flow(cd_area: float, delta_p: float, rho: float) -> float:
    return float(cd_area * np.sqrt(2.0 * delta_p / rho))


def flowmeter_coefficient(run: RunData, rho: float) -> float | None:
    """`Cd A` (m^2) of the by-pass from the run's steady flowmeter reading and pressure drop, or None without
    them (metadata `leakage_flowmeter_steady`, `leakage_delta_p_steady`)."""
    q_meter = run.extra("leakage_flowmeter_steady")
    dp_meter = run.extra("leakage_delta_p_steady")
    if q_meter and dp_meter and abs(dp_meter) > 1e5:
        return abs(float(q_meter)) / np.sqrt(2.0 * abs(float(dp_meter)) / rho)
    return None


def flowmeter_relative_u95(run: RunData) -> float | None:
    """Relative 95 % uncertainty of the run's steady flowmeter reading from the stated accuracy in its metadata,
    (`flowmeter_accuracy_of_reading` x |Q| + `flowmeter_accuracy_floor`) / |Q|, or None without them."""
    q = run.extra("leakage_flowmeter_steady")
    rel, floor = run.extra("flowmeter_accuracy_of_reading"), run.extra("flowmeter_accuracy_floor")
    if not q or rel is None:
        return None
    return (float(rel) * abs(float(q)) + float(floor or 0.0)) / abs(float(q))


def estimate_leakage(runs: Sequence[RunData], ctx: StageContext, theta: np.ndarray, rho: float,
                     internal_flow: float, windows: Sequence[float | None] = (2.5,),
                     held: Sequence[str] = (), scales: np.ndarray | None = None) -> list[LeakageEstimate]:
    """Per-run `Cd A` of the by-pass restrictor and the flows at 270 bar (calibrated unit `theta` held), fitted
    on the calibration's windows; the runs named in `held` are not fitted: their coefficient is the flowmeter's
    (`flowmeter_coefficient`). `scales`: the residual scale per closed-loop output (SI) to fit each run at in one
    pass; None (the Calibrator's choice): two passes, 2 % of each channel's spread, then the run's own residual
    RMS (measured on the default campaign: one pass at the unit's scales moved the coefficients by up to 1.5 %
    and changed their 95 % intervals by -11 to +104 %, so the run's own scales stay)."""
    model = ctx.model
    k = list(model.param_names).index(COEFFICIENT)
    # one coefficient per run: a pass that stops on its iteration limit keeps its best iterate (logged) rather
    # than failing the whole calibration after the unit's parameters were found
    closed = replace(default_stages(model, tuple(windows))[-1], strict=False, reweight=scales is None)
    out = []
    for run in runs:
        meter = run.extra("leakage_at_270bar")
        meter = float(meter) if meter else None
        predicted = flowmeter_coefficient(run, rho)
        if run.name in held:
            if predicted is None:
                raise BadInputError(run.name, "a held-out injected-leakage run needs its steady flowmeter reading "
                                    "(metadata leakage_flowmeter_steady, leakage_delta_p_steady)")
            flow = _orifice_flow(predicted, REFERENCE_DELTA_P, rho)
            rel = flowmeter_relative_u95(run)  # Cd A is proportional to the reading
            ci = (predicted * (1.0 - rel), predicted * (1.0 + rel)) if rel is not None else (float("nan"),) * 2
            out.append(LeakageEstimate(run.name, predicted, ci, flow, internal_flow,
                                       meter, flow / meter - 1.0 if meter else None, "flowmeter"))
            continue
        guess = 1e-7 if predicted is None else predicted
        space = ParameterSpace((COEFFICIENT,), (k,), np.array([guess]), np.array([0.3 * guess]), ("m^2",),
                               np.array([-3.0]), np.array([3.0]))
        unit_area = with_unit_restrictor(run)
        c = replace(ctx, base_params=theta.copy(), nuisance="per-run")
        c.base_params[k] = guess
        delta, result, problem, _ = fit_stage(closed, [unit_area], space, np.zeros(1), c, scales=scales)
        unc = analyse(result.jacobian, result.residuals, problem.segments, space, result.x)
        cda, sd = float(unc.estimate[0]), float(unc.std[0])
        flow = _orifice_flow(cda, REFERENCE_DELTA_P, rho)
        out.append(LeakageEstimate(run.name, cda, (cda - Z95 * sd, cda + Z95 * sd), flow, internal_flow, meter,
                                   flow / meter - 1.0 if meter else None))
    return out


def with_unit_restrictor(run: RunData) -> RunData:
    """The run with a `restrictor_area` input of 1 m^2, so that the model's `restrictor_cd` stands for Cd*A."""
    return RunData(run.name, run.time, {**run.channels, "restrictor_area": np.ones_like(run.time)}, run.metadata)


