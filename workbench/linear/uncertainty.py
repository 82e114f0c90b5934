"""Uncertainty of the linear-analysis results from the calibrated parameters' covariance.

A calibration gives each estimated parameter a posterior standard deviation and their correlation matrix
(the `fit` folder's `summary.json` and `correlation.parquet`, reports/SCHEMAS.md). `propagate` carries that
covariance to the headline numbers of one operating point (Kp, the system pressure gain, omega_h, zeta_h, the
gain and phase margins, the bandwidth) by first-order sensitivities: each parameter is moved by a small
fraction of its standard deviation either side (central differences of two full `analyze_point` runs), the
Jacobian J of the quantities is formed, and Var(y) = J Sigma J^T (the law of propagation of uncertainty,
GUM, JCGM 100:2008, sec. 5.1). The expanded uncertainty U95 = 1.96 sigma assumes the linearised quantity is
normal (coverage 95 %). A quantity that is infinite at the point (a margin without a crossover) or changes by
a jump across the step (a crossover that appears or vanishes) has no U (None).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench_data.errors import BadInputError

#: coverage factor of a 95 % interval of a normal quantity (GUM, JCGM 100:2008, G.3)
K95 = 1.959964
#: the headline numbers whose uncertainty is propagated: PointSummary field -> SI unit
QUANTITIES = {
    "Kq": "m^2/s", "Kc": "m^3/(s*Pa)", "Kp": "Pa/m", "Kp_system": "Pa/m", "omega_h": "rad/s", "zeta_h": "1",
    "gain_margin_db": "dB",
    "phase_margin_deg": "deg", "bandwidth_hz": "Hz", "gain_crossover_hz": "Hz",
}
#: a step of this many standard deviations either side (small against the curvature of the quantities over one
#: sigma, large against the trim's convergence noise)
STEP_SIGMAS = 0.1


@dataclass(frozen=True)
class ParameterCovariance:
    """Estimated parameters (model names), their values, standard deviations and correlation (SI)."""

    names: tuple[str, ...]
    std: np.ndarray
    correlation: np.ndarray
    source: str = ""

    @property
    def covariance(self) -> np.ndarray:
        return self.correlation * np.outer(self.std, self.std)


def covariance_from_fit(folder: str | Path, names: Sequence[str] | None = None) -> ParameterCovariance:
    """The posterior covariance of a `fit` result folder: `parameters[].std` and `correlation.parquet`.

    Parameters
    ----------
    folder
        A fit folder written by `workbench fit`.
    names
        Keep only these parameters (e.g. those the model has); None: every parameter with a finite std.

    Returns
    -------
    ParameterCovariance
    """
    from bench_data.results import read_json, read_table

    folder = Path(folder)
    summary_path = folder / "summary.json"
    if not summary_path.is_file():
        raise BadInputError(folder, "not a fit result folder (no summary.json)")
    summary = read_json(summary_path)
    if not isinstance(summary, dict) or summary.get("kind") != "fit":
        raise BadInputError(summary_path, "not the summary of a fit result folder (kind is not 'fit')")
    params = [p for p in summary.get("parameters") or [] if isinstance(p, dict)]
    std = {p.get("name"): p.get("std") for p in params}
    table = read_table(folder / str(summary.get("correlation") or "correlation.parquet"))
    order = [c for c in table.columns if c not in ("parameter", "name")]
    corr = table[order].to_numpy(dtype=float)
    keep = [i for i, n in enumerate(order)
            if isinstance(std.get(n), int | float) and math.isfinite(std[n]) and std[n] > 0
            and (names is None or n in names)]
    if not keep:
        raise BadInputError(summary_path, "no estimated parameter with a finite posterior 'std' to propagate")
    sub = corr[np.ix_(keep, keep)]
    if not np.all(np.isfinite(sub)):
        raise BadInputError(folder / "correlation.parquet", "correlation matrix holds non-finite values")
    return ParameterCovariance(tuple(order[i] for i in keep), np.array([float(std[order[i]]) for i in keep]),
                               sub, str(folder))


def _values(summary: Any) -> np.ndarray:
    out = []
    for key in QUANTITIES:
        v = getattr(summary, key)
        out.append(float(v) if v is not None and math.isfinite(v) else math.nan)
    return np.array(out)


def propagate(
    model: Any, params: Any, op: Any, cov: ParameterCovariance, *,
    evaluate: Callable[[Any, Any, Any], Any] | None = None, step_sigmas: float = STEP_SIGMAS,
) -> dict[str, Any]:
    """Expanded uncertainties (95 %) of the headline numbers at `op` from the parameters' covariance.

    Parameters
    ----------
    model, params
        The built model and the calibrated ParameterSet (the point of linearisation).
    op
        The operating point (`workbench.linear.OperatingPoint`).
    cov
        The parameters' covariance (`covariance_from_fit`); every name must be a model parameter.
    evaluate
        `(model, params, op) -> PointSummary`; default `analyze_point(...).summary`.
    step_sigmas
        The central-difference step, in standard deviations of each parameter.

    Returns
    -------
    dict
        `method`, `coverage`, `k`, `parameters` (names), `step_sigmas`, and `quantities`: name -> `{value,
        std, u95, unit}` (SI; std/u95 None where the quantity has no derivative), and `sensitivities`:
        quantity -> parameter -> d quantity / d parameter (SI).
    """
    from workbench.linear.analysis import analyze_point

    evaluate = evaluate or (lambda m, p, o: analyze_point(m, p, o).summary)
    values = params.as_dict() if hasattr(params, "as_dict") else dict(params.values)
    missing = [n for n in cov.names if n not in values]
    if missing:
        raise BadInputError("cov", f"parameter(s) {missing} are not parameters of the model")
    base = _values(evaluate(model, params, op))
    jac = np.zeros((len(QUANTITIES), len(cov.names)))
    for j, (name, sd) in enumerate(zip(cov.names, cov.std, strict=True)):
        h = step_sigmas * float(sd)
        x0 = float(values[name])
        up = _values(evaluate(model, params.replace(**{name: x0 + h}), op))
        down = _values(evaluate(model, params.replace(**{name: x0 - h}), op))
        slope = (up - down) / (2 * h)
        # a jump (a crossover appearing) is not a derivative: the one-sided slopes must agree in sign and size
        one_up, one_down = (up - base) / h, (base - down) / h
        jumpy = np.abs(one_up - one_down) > 0.5 * np.maximum(np.abs(one_up), np.abs(one_down)) + 1e-300
        jumpy &= np.abs(up - down) > 1e-6 * np.maximum(np.abs(base), 1e-300)
        slope[jumpy] = math.nan
        jac[:, j] = slope
    covariance = cov.covariance
    quantities, sensitivities = {}, {}
    for i, (key, unit) in enumerate(QUANTITIES.items()):
        row = jac[i]
        ok = math.isfinite(base[i]) and bool(np.all(np.isfinite(row)))
        std = float(math.sqrt(max(float(row @ covariance @ row), 0.0))) if ok else None
        quantities[key] = {"value": None if not math.isfinite(base[i]) else float(base[i]), "std": std,
                           "u95": None if std is None else K95 * std, "unit": unit}
        sensitivities[key] = {n: (float(v) if math.isfinite(v) else None) for n, v in zip(cov.names, row,
                                                                                           strict=True)}
    return {"method": "first-order sensitivities (central differences of the full analysis, "
                      f"±{step_sigmas:g} sigma), Var = J Sigma J^T (GUM JCGM 100:2008, 5.1)",
            "coverage": 0.95, "k": K95, "parameters": list(cov.names), "step_sigmas": step_sigmas,
            "covariance_source": cov.source, "quantities": quantities, "sensitivities": sensitivities}


def attach(record: dict[str, Any], result: dict[str, Any]) -> None:
    """Write the U95 of `result` into a point's summary record: `u95` (quantity -> U95, SI) and the margins'
    `gain_db_u95` / `phase_deg_u95` (what the LIN requirements read), in place."""
    q = result["quantities"]
    record["u95"] = {k: v["u95"] for k, v in q.items()}
    margins = record.setdefault("margins", {})
    margins["gain_db_u95"] = q["gain_margin_db"]["u95"]
    margins["phase_deg_u95"] = q["phase_margin_deg"]["u95"]
