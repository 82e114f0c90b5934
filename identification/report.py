"""A fit as a result folder: what `workbench fit` (and the demo) write.

`fit_and_write(runs, out, settings)` reads the bench run files, calibrates (`identification.Calibrator`), runs the
leakage step on injected-leakage runs, and writes the folder of reports/SCHEMAS.md (`fit`): summary.json,
estimates/validation/correlation tables, overlay plots, solver.log and calibrated.toml.
"""

from __future__ import annotations

from pathlib import Path


def _run_paths(paths: list[Path]) -> list[Path]:
    """Files as given; a folder stands for the bench run files in it (a campaign: its `run_*` files)."""
    from bench_data.errors import BadInputError

    found: list[Path] = []
    for p in paths:
        if p.is_dir():
            files = sorted(p.glob("run_*.parquet")) or sorted(p.glob("*.parquet"))
            if not files:
                raise BadInputError(str(p), "folder holds no bench run files (*.parquet)")
            found.extend(files)
        elif p.is_file():
            found.append(p)
        else:
            raise BadInputError(str(p), "no such file or folder")
    return _refuse_duplicates(found)


def _refuse_duplicates(files: list[Path]) -> list[Path]:
    """`files` unchanged, or `BadInputError` when one file (by its real path, or by identical bytes under
    another name) comes twice: it would weigh twice in the fit and count twice in the validation."""
    from bench_data.checksums import sha256_file
    from bench_data.errors import BadInputError

    by_path: dict[Path, Path] = {}
    by_digest: dict[str, Path] = {}
    for f in files:
        real = f.resolve()
        if real in by_path:
            raise BadInputError(str(f), f"given twice (also as {by_path[real]})")
        by_path[real] = f
        digest = sha256_file(f)
        if digest in by_digest:
            raise BadInputError(str(f), f"has the same content as {by_digest[digest]} (the same run given twice)")
        by_digest[digest] = f
    return files


def fit_and_write(runs: list[Path], out: Path, settings, params_file: Path | None = None,
                  config_file: Path | None = None, progress=None) -> dict:
    """Read the runs, calibrate, and write the result folder; returns the summary."""
    from bench_data.results import ResultFolder
    from identification.calibrator import Calibrator
    from identification.data import read_runs
    from workbench.model import ParameterSet

    files = _run_paths(runs)
    data = read_runs([str(f) for f in files])
    table = ParameterSet.from_toml(params_file) if params_file else ParameterSet.nominal()
    log_lines: list[str] = []

    def log(line: str) -> None:
        log_lines.append(line)
        if progress:
            progress(line)

    cal = Calibrator(model=None, table=table, log=log, **settings.calibrator_kwargs())  # bench configuration
    cal.check(data)  # every bad input is reported before anything is computed
    cal.fit(data)
    leakage = cal.leakage(data) if cal.leakage_runs_ else []
    summary = fit_summary(cal, data, leakage)
    inputs = files + [p for p in (params_file, config_file) if p is not None]
    with ResultFolder(out, command="fit", config=settings.model_dump(), inputs=inputs) as rf:
        write_fit_folder(rf, cal, summary, log_lines)
    return summary


def overlay_stems(runs: list[str]) -> dict[str, str]:
    """File stem of each held-out run's overlay figure: `overlay_<run>`, the run id (from the data, e.g. a
    `test_id`) made a safe, unique file name (`bench_data.paths.safe_name`), so no id can leave the folder."""
    from bench_data.paths import safe_name

    taken: set[str] = set()
    return {run: "overlay_" + safe_name(run, taken) for run in runs}


def fit_summary(cal, data, leakage) -> dict:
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
                   "cost": sol.cost, "warnings": [line for line in cal.log_ if "not identifiable" in line]},
        "solver_log": "solver.log",
        "identifiability": {"rank": res.rank, "n_parameters": len(res.parameters),
                            "condition_number": res.condition, "hac_lag_samples": res.hac_lag},
        "leakage": [{"run": e.run, "estimated_flow_270bar": e.estimated_flow_270bar, "flowmeter": e.flowmeter,
                     "leak_coefficient": e.leak_coefficient, "internal_flow_270bar": e.internal_flow_270bar}
                    for e in leakage],
        "method": res.settings,
        "figures": [{"file": stem, "caption": f"Held-out run {run}: measured and calibrated model"}
                    for run, stem in overlay_stems([s.run for s in cal.simulations_]).items()],
        "warnings": [line for line in cal.log_ if "not identifiable" in line],
    }


def write_fit_folder(rf, cal, summary: dict, log_lines: list[str]) -> None:
    """Tables (estimates in engineering units, validation, correlation), plots, log, calibrated.toml."""
    import numpy as np

    from bench_data.units import convert
    from identification.validation import overlay_figure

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
        fig = overlay_figure(sim, fits)
        rf.save_figure(fig, stems[sim.run])
        plt.close(fig)
    rf.write_summary(summary)
