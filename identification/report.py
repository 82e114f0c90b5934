"""A fit as a result folder: what `workbench fit` (and the demo) write.

`fit_to_folder(runs, calibrator, out)` fits the `Calibrator` to the runs (its leakage step included) and writes
the folder of reports/SCHEMAS.md (`fit`): summary.json, estimates/validation/correlation tables, overlay plots,
solver.log and calibrated.toml.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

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


def fit_summary(cal: Calibrator, data) -> dict:
    """summary.json of a fit (reports/SCHEMAS.md, `fit`)."""
    res = cal.result_
    params = []
    for p in res.parameters:
        entry = {"name": p.name, "unit": p.unit, "identifiable": p.identifiable, "nominal": p.nominal,
                 "sigma": p.sigma, "tolerance_low": p.tolerance_low, "tolerance_high": p.tolerance_high,
                 "estimate": p.estimate if p.identifiable else None,
                 "ci95_low": p.ci95_low if p.identifiable else None,
                 "ci95_high": p.ci95_high if p.identifiable else None,
                 "std": p.std if p.identifiable else None}
        if not p.identifiable:
            entry["note"] = (f"not determined by these runs (std {p.std / p.sigma:.3g} production tolerances); "
                             "calibrated.toml keeps the fitted value, meaningful only together with the others")
        params.append(entry)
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
                   "cost": sol.cost, "warnings": [w for w in cal.warnings_ if "not identifiable" in w]},
        "solver_log": "solver.log",
        "identifiability": {"rank": res.rank, "n_parameters": len(res.parameters),
                            "condition_number": res.condition, "hac_lag_samples": res.hac_lag},
        "leakage": [{"run": e.run, "estimated_flow_270bar": e.estimated_flow_270bar, "flowmeter": e.flowmeter,
                     "leak_coefficient": e.leak_coefficient, "internal_flow_270bar": e.internal_flow_270bar}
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
        "identifiable": [p["identifiable"] for p in rows],
    })
    fits = list(res.validation)
    rf.write_table("validation", {"run": [f.run for f in fits], "channel": [f.channel for f in fits],
                                  "fit_percent": [f.fit_percent for f in fits], "rms_si": [f.rms for f in fits],
                                  "residual_acf_lag1": [f.acf_lag1 for f in fits]})
    corr = np.asarray(res.correlation, dtype=float)
    rf.write_table("correlation", {"parameter": list(res.correlation_names),
                                   **{n: corr[:, k] for k, n in enumerate(res.correlation_names)}})
    rf.file("solver.log").write_text("\n".join(log_lines) + "\n", encoding="utf-8")
    cal.calibrated_table_.to_toml(rf.file("calibrated.toml"))
    import matplotlib.pyplot as plt

    stems = overlay_stems([sim.run for sim in cal.simulations_])
    for sim in cal.simulations_:
        fig = overlay_residual_figure(sim, fits)
        rf.save_figure(fig, stems[sim.run])
        plt.close(fig)
    rf.write_summary(summary)
