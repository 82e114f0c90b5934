"""`run_doe_to_folder`: run a sweep on the sweep engine and write a result folder of kind `doe`.

The folder holds `points.parquet` (one row per design point: `point`, the factors in their units, the same in SI
as `<factor>_si`, the responses in SI, `status`, `error`, `attempts`, `key`), `signals.parquet` when the sweep
keeps signals (long format: `point`, `time`, one column per signal), `sweep.json` (the validated sweep),
`summary.json` (counts and per-response statistics) and `manifest.json` (kind `doe`, the sweep file's SHA-256).

While the sweep runs, finished points live in a hidden store next to the destination
(`.<name>.doe-points/`); rerunning the same sweep to the same destination after an interruption (even
`kill -9`) skips what is stored. The store is deleted once the folder is in place.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from bench_data.errors import BadInputError
from workbench.doe.sweepfile import Sweep, load_sweep

STORE_INFO = "sweep.json"
POINTS = "points.parquet"
SIGNALS = "signals.parquet"


def store_for(out: str | Path) -> Path:
    """The hidden store of finished points of the sweep being written to `out`."""
    out = Path(out)
    return out.parent / f".{out.name}.doe-points"


def _is_doe_folder(path: Path) -> bool:
    try:
        return json.loads((path / "manifest.json").read_text(encoding="utf-8")).get("kind") == "doe"
    except (OSError, ValueError, AttributeError):
        return False


def check_destination(out: Path, overwrite: bool) -> None:
    """`out` can take a doe folder: absent, empty, or (with `overwrite`) a doe folder written before."""
    if out.exists() and not out.is_dir():
        raise BadInputError(str(out), "exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not _is_doe_folder(out):
            raise BadInputError(str(out), "exists and is not a doe result folder (choose another out)")
        if not overwrite:
            raise BadInputError(str(out), "holds a finished doe result (choose another out, or overwrite)")
    if not out.resolve().parent.is_dir():
        raise BadInputError(str(out), f"folder {str(out.resolve().parent)!r} does not exist")


def run_doe_to_folder(
    sweep: Sweep | str | Path,
    out: str | Path,
    scheduler: str | None = None,
    workers: int | None = None,
    *,
    retries: int = 2,
    overwrite: bool = False,
    progress: Callable[[Any], None] | bool | None = None,
) -> dict[str, Any]:
    """Run every point of `sweep` on the sweep engine and write the `doe` result folder `out`.

    Parameters
    ----------
    sweep : Sweep or path
        A `Sweep` (`make_sweep`) or a sweep file (`load_sweep`; validated before anything runs).
    out : path
        The result folder (absent or empty; a finished doe folder only with `overwrite`).
    scheduler, workers, retries, progress
        As `workbench.sweep.run_sweep` (None: a LocalCluster sized to the machine).
    overwrite : bool
        Replace a doe folder written before.

    Returns
    -------
    dict
        The summary (also `summary.json`): points, done, skipped, failed, and per response min/mean/max.
    """
    from workbench.doe.responses import evaluate_point
    from workbench.results import ResultFolder
    from workbench.sweep import run_sweep

    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    out = Path(out)
    check_destination(out, overwrite)
    store = store_for(out)
    store.mkdir(exist_ok=True)
    info = {"sweep": sweep.describe(), "points": len(sweep.design), "out": str(out)}
    tmp = store / f".{STORE_INFO}.tmp"
    tmp.write_text(json.dumps(info, indent=2, sort_keys=True, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, store / STORE_INFO)
    result = run_sweep(evaluate_point, sweep.points(), store, scheduler=scheduler, workers=workers,
                       retries=retries, progress=progress)
    columns, signals = _table(sweep, result)
    summary = _summary(sweep, result, columns)
    config = sweep.describe()
    inputs = [sweep.source] if sweep.source is not None else []
    with ResultFolder(out, command="doe run", config=config, seed=sweep.seed, inputs=inputs, kind="doe") as rf:
        rf.write_table("points", columns)
        if signals is not None:
            rf.write_table("signals", signals)
        rf.write_json("sweep.json", config)
        rf.write_summary(summary)
    shutil.rmtree(store, ignore_errors=True)
    return summary


def _table(sweep: Sweep, result: Any) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """points x factors x responses (and the long signals table)."""
    n = len(sweep.design)
    cols: dict[str, Any] = {"point": np.arange(n, dtype=np.int64)}
    for j, f in enumerate(sweep.factors):
        values = [row[j] for row in sweep.design.rows]
        if f.categorical:
            cols[f.name] = np.array([str(v) for v in values], dtype=object)
        else:
            cols[f.name] = np.array(values, dtype=float)
            cols[f"{f.name}_si"] = np.array([f.to_si(v) for v in values], dtype=float)
    outcomes = list(result)
    names: list[str] = []
    for o in outcomes:
        for k in (o.value or {}):
            if k != "_signals" and k not in names:
                names.append(k)
    for name in names:
        cols[name] = np.array([float((o.value or {}).get(name, np.nan)) for o in outcomes], dtype=float)
    cols["status"] = np.array([o.status for o in outcomes], dtype=object)
    cols["error"] = np.array([o.error or "" for o in outcomes], dtype=object)
    cols["attempts"] = np.array([o.attempts for o in outcomes], dtype=np.int64)
    cols["key"] = np.array([o.key for o in outcomes], dtype=object)
    signals = None
    if sweep.setup.get("signals"):
        parts: dict[str, list[np.ndarray]] = {"point": [], "time": []}
        for s in sweep.setup["signals"]:
            parts[s] = []
        for i, o in enumerate(outcomes):
            sig = (o.value or {}).get("_signals")
            if not sig:
                continue
            parts["point"].append(np.full(len(sig["time"]), i, dtype=np.int64))
            for k in ("time", *sweep.setup["signals"]):
                parts[k].append(np.asarray(sig[k], dtype=float))
        signals = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in parts.items()}
    return cols, signals


def _summary(sweep: Sweep, result: Any, cols: dict[str, Any]) -> dict[str, Any]:
    from workbench.doe.responses import UNITS

    responses = {}
    for name in cols:
        if name in ("point", "status", "error", "attempts", "key") or name in sweep.design.names or \
                name.endswith("_si") and name[:-3] in sweep.design.names:
            continue
        v = np.asarray(cols[name], dtype=float)
        ok = v[np.isfinite(v)]
        responses[name] = {"unit": UNITS.get(name, ""), "finite": int(ok.size),
                           "min": float(ok.min()) if ok.size else None,
                           "mean": float(ok.mean()) if ok.size else None,
                           "max": float(ok.max()) if ok.size else None}
    return {"name": sweep.name, "design": sweep.design.kind, "points": len(sweep.design),
            "done": int(sum(s == "done" for s in cols["status"])), "failed": result.failed,
            "computed": result.done, "skipped": result.skipped, "wall_time_s": round(result.wall_time, 3),
            "factors": list(sweep.design.names), "responses": responses,
            "errors": sorted({e for e in cols["error"] if e})[:10]}


def read_points(folder: str | Path):
    """The `points.parquet` table of a doe folder as a pandas DataFrame."""
    import pandas as pd

    folder = Path(folder)
    if not _is_doe_folder(folder):
        raise BadInputError(str(folder), "is not a doe result folder (no manifest of kind doe)")
    return pd.read_parquet(folder / POINTS)


def doe_status(folder: str | Path) -> dict[str, Any]:
    """Where a sweep to `folder` stands: finished (its counts), or running/interrupted (points stored so far)."""
    from workbench.sweep import read_store

    folder = Path(folder)
    store = store_for(folder)
    if store.is_dir() and (store / STORE_INFO).exists():
        info = json.loads((store / STORE_INFO).read_text(encoding="utf-8"))
        statuses = [r["status"] for r in read_store(store)]
        return {"folder": str(folder), "state": "incomplete", "points": info["points"],
                "done": statuses.count("done"), "failed": statuses.count("failed"),
                "remaining": info["points"] - len(statuses), "name": info["sweep"]["name"]}
    if _is_doe_folder(folder):
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        return {"folder": str(folder), "state": "complete", "points": summary["points"], "done": summary["done"],
                "failed": summary["failed"], "remaining": 0, "name": summary["name"]}
    raise BadInputError(str(folder), "no doe result folder and no sweep running to it")
