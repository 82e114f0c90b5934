"""`linearize_to_folder`: trim, linearise, analyse and sweep, written as a `linearize` result folder.

The public function behind `workbench linearize`; the demo and scripted sweeps call it too.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any


def linearize_to_folder(
    model: Any,
    params: Any,
    operating_point: Any,
    out: str | Path,
    *,
    sweep: Any = None,
    config: Mapping[str, Any] | None = None,
    inputs: Iterable[str | Path] = (),
    overwrite: bool = False,
    progress: Callable[[str], None] = lambda _message: None,
    covariance: Any = None,
) -> dict[str, Any]:
    """Trim and linearise `model` with `params` at `operating_point` (and along `sweep`), write `out`.

    Parameters
    ----------
    model, params
        The built EHSA model and its parameter values (a ParameterSet).
    operating_point
        A `workbench.linear.OperatingPoint` (`parse_at("ps=345 bar, load=30 %")` gives one).
    out
        The result folder; checked before anything is computed.
    sweep
        A `workbench.linear.SweepSpec` (`parse_sweep("leak=0:6 L/min:13")`), or None.
    config, inputs, overwrite
        Recorded in the manifest / hashed into it / replace an earlier result folder at `out`.
    progress
        Called with a line of text as each stage finishes.
    covariance
        A `workbench.linear.uncertainty.ParameterCovariance` (`covariance_from_fit(fit_folder)`), or None:
        the U95 of Kp, omega_h, zeta_h, the margins and the bandwidth at the point and at every sweep point are
        propagated from it (`uncertainty.propagate`) and recorded (`u95`, `margins.*_u95`, `uncertainty`).

    Returns
    -------
    dict
        The summary written to `summary.json`.
    """
    from bench_data.results import ResultFolder
    from workbench.linear import analysis

    settings = {**dict(config or {}), "model_config": _model_config(model)}
    folder = ResultFolder(out, command="linearize", config=settings, inputs=inputs, overwrite=overwrite)
    point = analysis.analyze_point(model, params, operating_point)
    progress("trimmed and linearised at the operating point")
    points = []
    if sweep is not None:
        progress(f"sweeping {sweep.key} over {len(sweep.values)} points ...")
        points = analysis.sweep(model, params, operating_point, sweep)
    summary = build_summary(point, sweep, points)
    if covariance is not None:
        _propagate(model, params, operating_point, sweep, covariance, summary, progress)
    summary["dKp_system_dleak"] = analysis.pressure_gain_leak_sensitivity(model, params, operating_point)
    with folder as rf:
        write_folder(rf, model, point, sweep, points, summary)
    return summary


def _propagate(model: Any, params: Any, op: Any, spec: Any, cov: Any, summary: dict[str, Any],
               progress: Callable[[str], None]) -> None:
    from workbench.linear import uncertainty

    progress(f"propagating the covariance of {len(cov.names)} parameters ({2 * len(cov.names)} analyses per "
             "point) ...")
    result = uncertainty.propagate(model, params, op, cov)
    uncertainty.attach(summary, result)
    summary["uncertainty"] = result
    if spec is not None:
        for point_op, record in zip(spec.points(op), summary.get("sweep", []), strict=True):
            uncertainty.attach(record, uncertainty.propagate(model, params, point_op, cov))
        progress(f"propagated at {len(summary.get('sweep', []))} sweep points")


def _model_config(model: Any) -> dict[str, Any]:
    import dataclasses

    config = getattr(model, "config", None)
    return dataclasses.asdict(config) if dataclasses.is_dataclass(config) else {}


def build_summary(point: Any, spec: Any, points: list) -> dict[str, Any]:
    """summary.json: the point's record, its unit legend, and for a sweep the per-point records."""
    from workbench.linear import analysis

    summary = analysis.summary_record(point)
    summary["units"] = UNITS
    summary["method"] = {**METHOD, "small_signal_conventions": list(point.summary.notes)}
    summary["warnings"] = [w for pt in [point, *points] for w in anomalies(pt)]
    if spec is not None:
        si_unit = SWEEP_SI_UNITS.get(spec.quantity, "")
        summary["sweep_variable"] = SWEEP_VARIABLES.get((spec.attr, spec.quantity), spec.key)
        summary["sweep_unit"] = si_unit
        summary["sweep_display_unit"] = spec.unit
        records = []
        for value, shown, pt in zip(spec.values, spec.display, points, strict=True):
            records.append({"value": value, "display_value": shown, **analysis.summary_record(pt)})
        kp = [r["Kp_system"] for r in records]
        slopes = analysis.pressure_gain_sensitivity(spec.values, kp)
        for record, slope in zip(records, slopes, strict=True):
            record["dKp_system_dvalue"] = float(slope)
        summary["sweep"] = records
    return summary


METHOD = {
    "trim": "steady state of the nonlinear DAE by pseudo-transient continuation, then Newton on the command "
    "that puts the rod at the requested position (workbench.linear.trim)",
    "linearisation": "CasADi Jacobians at the trim, algebraic leakage flows eliminated (A = fx - fz gz^-1 gx), "
    "seal wear held (quasi-static)",
    "valve_coefficients": "Kq, Kc from the model's metering flows, QL = (Q1 - Q2)/2, pL = p1 - p2 (Merritt 1967)",
    "hydraulic_mode": "omega_h and zeta_h of one pole pair, the lowest oscillatory pair of spool -> rod velocity; "
    "omega_h_rigid = sqrt(K_h / m) is Merritt's rigid-link formula, shown for comparison",
    "margins": "python-control stability_margins on the frequency response of the loop broken at the position "
    "error; bandwidth: python-control bandwidth (-3 dB) of command -> rod position",
    "feature": "f_HALeak = RMS(spool)/RMS(delta p) for a 0.5 mm, 0.2 Hz command on the linear model plus trim",
}
def anomalies(point: Any) -> list[str]:
    """One line per finding an engineer must disposition: an unstable loop, a weakly converged trim."""
    s = point.summary
    where = ", ".join(f"{k}={v:.4g}" for k, v in s.operating_point.items() if isinstance(v, float))
    found = []
    unstable = [re_ for re_, _ in s.closed_loop_poles if re_ > 0.0]
    if unstable:
        found.append(f"closed loop unstable ({len(unstable)} right-half-plane poles) at {where}")
    if s.trim_residual > 1e-9:
        found.append(f"trim residual {s.trim_residual:.1e} (scaled) at {where}")
    return found


UNITS = {
    "Kq": "m^2/s", "Kc": "m^3/(s*Pa)", "Kp": "Pa/m", "Kp_system": "Pa/m", "omega_h": "rad/s", "zeta_h": "1",
    "omega_mode": "rad/s", "omega_h_rigid": "rad/s",
    "hydraulic_stiffness": "N/m", "moving_mass": "kg", "gain_margin_db": "dB", "phase_margin_deg": "deg",
    "gain_crossover_hz": "Hz", "phase_crossover_hz": "Hz", "bandwidth_hz": "Hz", "leak_feature": "m/Pa",
    "spool_gain": "m/A", "spool_bandwidth_hz": "Hz", "min_dynamic_stiffness": "N/m",
    "dKp_system_dleak": "(Pa/m)/(m^3/s)", "min_dynamic_stiffness_hz": "Hz",
    "spool_position": "m", "delta_p": "Pa",
    "load_force": "N", "stall_force": "N", "seal_gap": "m",
    "closed_loop_poles": "rad/s", "closed_loop_zeros": "rad/s",
}
SWEEP_VARIABLES = {
    ("supply_pressure", "pressure"): "supply_pressure", ("return_pressure", "pressure"): "return_pressure",
    ("load", "fraction"): "load_fraction", ("load", "force"): "load_force", ("rod_position", "length"):
    "rod_position", ("leak", "flow"): "leakage", ("leak", "length"): "seal_gap",
    ("oil_temperature", "temperature"): "oil_temperature",
}
SWEEP_SI_UNITS = {"pressure": "Pa", "fraction": "1", "force": "N", "length": "m", "flow": "m^3/s",
                  "temperature": "K", "number": ""}


def write_folder(rf: Any, model: Any, point: Any, spec: Any, points: list, summary: dict[str, Any]) -> None:
    """summary.json, the state-space matrices, the sweep table and the figures."""
    from workbench.linear import plots
    from workbench.linear.linearize import linearize

    rf.write_summary(summary)
    full = linearize(model, point.trim, name="ehsa")
    rf.write_json("state_space.json", _matrices(full, "the whole model (closed loop), all inputs and outputs"))
    rf.write_json("transfer_functions.json", {
        name: _matrices(sys, name.replace("_", " ")) for name, sys in point.systems.items()})
    rf.save_figure(plots.bode_figure(point), "bode")
    rf.save_figure(plots.pole_map_figure(point), "poles")
    rf.save_figure(plots.step_figure(point), "step")
    rf.save_figure(plots.stiffness_figure(model, point), "stiffness")
    if spec is not None:
        rf.write_table("sweep", _sweep_columns(summary["sweep"]))
        rf.save_figure(plots.sweep_figure(spec.display, points, f"{spec.key} ({spec.unit})"), "sweep")


def _matrices(sys: Any, description: str) -> dict[str, Any]:
    import numpy as np

    return {
        "description": description, "states": list(sys.state_labels), "inputs": list(sys.input_labels),
        "outputs": list(sys.output_labels), "units": "SI", "A": np.asarray(sys.A), "B": np.asarray(sys.B),
        "C": np.asarray(sys.C), "D": np.asarray(sys.D),
    }


SWEEP_COLUMNS = ("value", "display_value", "Kq", "Kc", "Kp", "Kp_system", "dKp_system_dvalue", "omega_h",
                 "omega_mode", "omega_h_rigid", "zeta_h", "hydraulic_stiffness", "gain_margin_db",
                 "phase_margin_deg",
                 "gain_crossover_hz", "phase_crossover_hz", "bandwidth_hz", "leak_feature", "spool_position",
                 "delta_p", "seal_gap")


def _sweep_columns(records: list[dict[str, Any]]) -> dict[str, list[float]]:
    return {c: [float("nan") if r.get(c) is None else float(r[c]) for r in records] for c in SWEEP_COLUMNS}
