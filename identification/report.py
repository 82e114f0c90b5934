"""A fit as a result folder: what `workbench fit` (and the demo) write.

`fit_to_folder(runs, calibrator, out)` fits the `Calibrator` to the runs (its leakage step included) and writes
the folder of reports/SCHEMAS.md (`fit`): summary.json, estimates/validation/correlation tables, overlay plots,
solver.log and calibrated.toml.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from identification.calibrator import Calibrator


def fit_to_folder(runs: Sequence[Any], calibrator: Calibrator, out: str | Path, *,
                  inputs: Sequence[str | Path] = (), config: Mapping[str, Any] | None = None,
                  overwrite: bool = False, progress: Callable[[str], None] | None = None) -> dict:
    """Fit `calibrator` to `runs` and write the result folder `out`; returns the summary (summary.json).

    Parameters
    ----------
    runs : sequence of bench_data.BenchRun or identification.data.RunData
        The unit's runs (e.g. `identification.data.read_runs(paths)`).
    calibrator : Calibrator
        The settings; it is fitted in place (its learned attributes are set) and its `log` hyper-parameter is
        left as it is (the progress lines go to `progress` and solver.log).
    out : path
        The result folder to write (written in one go after the fit: nothing is written on a bad input).
    inputs : sequence of paths
        Files to record in the manifest (run files, parameter and config files).
    config : mapping or None
        The settings to record in the manifest; None: the calibrator's fitted settings.
    overwrite : bool
        Replace an earlier result folder of the workbench at `out` (`bench_data.results.check_output`: nothing
        else is ever replaced; checked before the fit).
    progress : callable or None
        Called with each progress line.

    Returns
    -------
    dict
        The summary written to summary.json.
    """
    from bench_data.errors import BadInputError
    from bench_data.results import ResultFolder, check_output
    from workbench.model import ParameterSet

    if calibrator.table is not None and not isinstance(calibrator.table, ParameterSet):
        raise BadInputError("calibrator", "its table must be a workbench.model.ParameterSet (the folder holds "
                            "calibrated.toml and estimates in engineering units)")
    inputs = [Path(p) for p in inputs]
    check_output(out, inputs, overwrite=overwrite)
    own_log = calibrator.log

    def log(line: str) -> None:
        if own_log:
            own_log(line)
        if progress:
            progress(line)

    calibrator.set_params(log=log)
    try:
        calibrator.fit(runs)
    finally:
        calibrator.set_params(log=own_log)
    data = Calibrator._data(runs)
    summary = fit_summary(calibrator, data)
    settings = dict(config) if config is not None else calibrator.result_.settings
    with ResultFolder(out, command="fit", config=settings, inputs=inputs, overwrite=overwrite) as rf:
        write_fit_folder(rf, calibrator, summary, calibrator.log_)
    return summary


def overlay_stems(runs: list[str]) -> dict[str, str]:
    """File stem of each held-out run's overlay figure: `overlay_<run>`, the run id (from the data, e.g. a
    `test_id`) made a safe, unique file name (`bench_data.paths.safe_name`), so no id can leave the folder."""
    from bench_data.paths import safe_name

    taken: set[str] = set()
    return {run: "overlay_" + safe_name(run, taken) for run in runs}


#: the fields of each entry of summary.json's `parameters` (reports/SCHEMAS.md), every one always present
PARAMETER_FIELDS = ("name", "unit", "nominal", "tolerance_low", "tolerance_high", "bound_low", "bound_high",
                    "estimate", "ci95_low", "ci95_high", "std", "prior_std", "std_ratio", "data_share",
                    "determination", "determination_reason", "at_bound", "used_value")


def summary_entry(p) -> dict:
    """summary.json's entry of one `ParameterEstimate` (SI; `PARAMETER_FIELDS`, all present; an infinite
    interval, possible only without the prior, becomes null)."""
    from bench_data.results import to_jsonable

    return {k: to_jsonable(getattr(p, k)) for k in PARAMETER_FIELDS}


def _leakage_u95(e, data) -> dict:
    """± expanded uncertainties (m^3/s) of a run's leakage at 270 bar: the estimate's from its coefficient's 95 %
    interval (the orifice flow is proportional to Cd A), the flowmeter's from the stated accuracy in the run's
    metadata (`flowmeter_accuracy_of_reading` x reading + `flowmeter_accuracy_floor`); None where unknown."""
    lo, hi = e.leak_coefficient_ci95
    # a held-out run's estimate is the flowmeter's own reading (source "flowmeter"): its agreement with the
    # flowmeter is no evidence, so it carries no estimate uncertainty and CAL-005 cannot count it as agreeing
    u_est = (abs(e.estimated_flow_270bar) * 0.5 * (hi - lo) / e.leak_coefficient
             if e.leak_coefficient and np.isfinite(hi - lo) and e.source != "flowmeter" else None)
    run = next((r for r in data if getattr(r, "name", None) == e.run), None)
    rel = run.extra("flowmeter_accuracy_of_reading") if run is not None else None
    floor = run.extra("flowmeter_accuracy_floor") if run is not None else None
    u_meter = (float(rel) * abs(e.flowmeter) + float(floor or 0.0)
               if e.flowmeter is not None and rel is not None else None)
    return {"estimated_flow_270bar_u95": u_est, "flowmeter_u95": u_meter}


def fit_summary(cal: Calibrator, data) -> dict:
    """summary.json of a fit (reports/SCHEMAS.md, `fit`)."""
    res = cal.result_
    params = [summary_entry(p) for p in res.parameters]
    roles = {r: "fit" for r in res.fit_runs} | {r: "holdout" for r in res.holdout_runs}
    runs = []
    for r in data:
        m = r.metadata
        item = {"id": r.name, "role": roles.get(r.name, "excluded"), "supply_fraction": m.get("supply_fraction"),
                "load_fraction": m.get("load_fraction"), "leakage_setting": m.get("leakage_setting")}
        if r.name in cal.excluded_:
            item["reason"] = cal.excluded_[r.name]
        runs.append(item)
    validation: dict[str, dict[str, float]] = {}
    for f in res.validation:
        validation.setdefault(f.run, {})[f.channel] = f.fit_percent
    sol = cal.solver_result_
    unit_meta = data[0].metadata
    return {
        "unit": {"part_number": unit_meta.get("part_number", ""), "serial_number": res.unit or ""},
        "parameters": params,
        "validation": [{"run": k, "fit": v} for k, v in validation.items()],
        "runs": runs,
        "correlation": "correlation.parquet",
        "solver": {"name": "Levenberg-Marquardt (Gauss-Newton Hessian), fixed-step trapezoid then IDAS",
                   "status": sol.status, "converged": sol.converged, "iterations": sol.iterations,
                   "cost": sol.cost, "warnings": [w for w in cal.warnings_ if "not determined" in w]},
        "solver_log": "solver.log",
        "identifiability": {"rank": res.rank, "n_parameters": len(res.parameters),
                            "condition_number": res.condition, "hac_lag_samples": res.hac_lag,
                            "determined": sum(p["determination"] == "determined" for p in params),
                            "partly_determined": sum(p["determination"] == "partly determined" for p in params),
                            "not_determined": sum(p["determination"] == "not determined" for p in params)},
        "noise_model": res.noise_model,
        "leakage": [{"run": e.run, "estimated_flow_270bar": e.estimated_flow_270bar, "flowmeter": e.flowmeter,
                     "leak_coefficient": e.leak_coefficient, "internal_flow_270bar": e.internal_flow_270bar,
                     "leak_coefficient_ci95_low": e.leak_coefficient_ci95[0],
                     "leak_coefficient_ci95_high": e.leak_coefficient_ci95[1], "source": e.source,
                     "held_out": e.run in res.holdout_runs, **_leakage_u95(e, data)}
                    for e in res.leakage],
        "method": res.settings,
        "figures": [{"file": stem, "caption": f"Held-out run {run}: measured and calibrated model, residual below"}
                    for run, stem in overlay_stems([s.run for s in cal.simulations_]).items()],
        "warnings": list(res.warnings),
    }


def overlay_residual_figure(sim, fits):
    """Measured vs calibrated model per channel, each with its residual (measured - model) in a panel below, in
    the channel's engineering unit; the run and the fit are in each title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from identification.validation import _DISPLAY

    chans = list(sim.measured)
    fig, axes = plt.subplots(2 * len(chans), 1, figsize=(8, 2.9 * len(chans)), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [3, 1] * len(chans)})
    fit_of = {f.channel: f.fit_percent for f in fits if f.run == sim.run}
    for i, c in enumerate(chans):
        ax, res = axes[2 * i, 0], axes[2 * i + 1, 0]
        unit, k = _DISPLAY.get(c, ("SI", 1.0))
        ax.plot(sim.time, sim.measured[c] * k, lw=0.8, label="measured")
        ax.plot(sim.time, sim.simulated[c] * k, lw=0.8, ls="--", label="calibrated model")
        ax.set_ylabel(f"{c} [{unit}]")
        ax.set_title(f"held-out run {sim.run}: {c}, fit {fit_of.get(c, float('nan')):.1f} %", fontsize=9)
        ax.grid(True, alpha=0.3)
        res.plot(sim.time, (sim.measured[c] - sim.simulated[c]) * k, lw=0.6, color="C3")
        res.axhline(0.0, color="k", lw=0.5)
        res.set_ylabel(f"residual [{unit}]", fontsize=8)
        res.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def write_fit_folder(rf, cal: Calibrator, summary: dict, log_lines: Sequence[str]) -> None:
    """Tables (estimates in engineering units, validation, correlation), plots, log, calibrated.toml."""
    import numpy as np

    from bench_data.units import convert

    res = cal.result_
    eng = {p.name: cal.calibrated_table_.spec(p.name).eng_unit for p in res.parameters}

    def to_eng(name: str, unit: str, v: float | None) -> float:
        return float("nan") if v is None or not np.isfinite(v) else convert(v, unit, eng[name])

    rows = summary["parameters"]
    rf.write_table("estimates", {
        "parameter": [p["name"] for p in rows], "unit": [eng[p["name"]] for p in rows],
        "estimate": [to_eng(p["name"], p["unit"], p["estimate"]) for p in rows],
        "ci95_low": [to_eng(p["name"], p["unit"], p["ci95_low"]) for p in rows],
        "ci95_high": [to_eng(p["name"], p["unit"], p["ci95_high"]) for p in rows],
        "nominal": [to_eng(p["name"], p["unit"], p["nominal"]) for p in rows],
        "prior_std": [to_eng(p["name"], p["unit"], p["prior_std"]) - to_eng(p["name"], p["unit"], 0.0)
                      for p in rows],
        "std_ratio": [p["std_ratio"] for p in rows],
        "data_share": [p["data_share"] for p in rows],
        "determination": [p["determination"] for p in rows],
        "used_value": [to_eng(p["name"], p["unit"], p["used_value"]) for p in rows],
    })
    fits = list(res.validation)
    rf.write_table("validation", {"run": [f.run for f in fits], "channel": [f.channel for f in fits],
                                  "fit_percent": [f.fit_percent for f in fits], "rms_si": [f.rms for f in fits],
                                  "residual_acf_lag1": [f.acf_lag1 for f in fits]})
    corr = np.asarray(res.correlation, dtype=float)
    rf.write_table("correlation", {"parameter": list(res.correlation_names),
                                   **{n: corr[:, k] for k, n in enumerate(res.correlation_names)}})
    rf.file("solver.log").write_text("\n".join(log_lines) + "\n", encoding="utf-8")
    annotate_calibrated_toml(rf.file("calibrated.toml"), cal.calibrated_table_, rows, unit=cal.result_.unit)
    import matplotlib.pyplot as plt

    stems = overlay_stems([sim.run for sim in cal.simulations_])
    for sim in cal.simulations_:
        fig = overlay_residual_figure(sim, fits)
        rf.save_figure(fig, stems[sim.run])
        plt.close(fig)
    rf.write_summary(summary)


def annotate_calibrated_toml(path: Path, table, rows: Sequence[Mapping[str, Any]],
                             unit: str | None = None) -> None:
    """Write `table` as calibrated.toml and say, in a header and on each estimated parameter's line, which value
    it holds: the estimate (with its classification and 95 % interval) or the nominal value kept for a
    parameter the runs did not determine; the same in a `[calibration]` table (`workbench.model.calibrated`),
    which downstream commands read to say which values they used. Readers of the parameters
    (`ParameterSet.from_toml`) read `[parameters]` only."""
    from bench_data.atomic import write_text_atomic
    from bench_data.units import convert
    from workbench.model.calibrated import calibration_table

    table.to_toml(path)
    by_name = {r["name"]: r for r in rows}
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        name = line.split("=", 1)[0].strip() if "=" in line and not line.startswith("#") else ""
        r = by_name.get(name)
        if r is not None:
            eng = table.spec(name).eng_unit
            lo, hi = (convert(v, r["unit"], eng) if v is not None else float("nan")
                      for v in (r["ci95_low"], r["ci95_high"]))
            kept = r["used_value"] != r["estimate"]
            est = convert(r["estimate"], r["unit"], eng)
            line = line.split("  #", 1)[0] + (
                f"  # nominal kept: {r['determination']} by the runs (estimate {est:.6g}, "
                f"95 % [{lo:.6g}, {hi:.6g}] {eng})" if kept else
                f"  # estimate, {r['determination']}: 95 % [{lo:.6g}, {hi:.6g}] {eng}, posterior std "
                f"{r['std_ratio']:.2f} of the tolerance")
        out.append(line)
    kept = [r["name"] for r in rows if r["used_value"] != r["estimate"]]
    head = ["# Calibrated by `workbench fit`: the estimated parameters hold their posterior estimate, except "
            "those the runs did not determine,",
            f"# which keep their nominal value: {', '.join(kept) or 'none'}. Every other parameter is the start "
            "table's value."]
    write_text_atomic(path, "\n".join(head + out + calibration_table(rows, unit)) + "\n")
