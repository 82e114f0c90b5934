"""The main job, `workbench demo`: inspect -> fit -> linearize -> report on the shipped reference campaign.

Each stage is the public function behind the matching command, so the demo shows exactly what an engineer gets
from `workbench bench inspect`, `workbench fit`, `workbench linearize` and `workbench report` run by hand. Each
stage writes its result folder under `out/`; the report reads those folders and nothing else.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REFERENCE = Path(__file__).resolve().parents[1] / "bench_data" / "reference"

#: Runs held out of the fit and used for validation (not fitted on): one per load level plus a leakage run.
HOLDOUT = ("run_05_s090_l60_q0p00", "run_07_s095_l30_q0p00", "run_13_s100_l30_q2p00")

#: `--quick`: four runs (three supplies and loads fitted, one held out) and 1 s fit windows.
QUICK_RUNS = ("run_01_s085_l30_q0p00", "run_04_s090_l30_q0p00", "run_11_s100_l60_q0p00", "run_07_s095_l30_q0p00")
QUICK_HOLDOUT = ("run_07_s095_l30_q0p00",)

#: The linear analysis: the seed's diagnostic condition (30 % of stall load, rod at null), swept over leakage up
#: to twice the seed's detection level of 3.03 L/min at 270 bar (section 5.3).
OPERATING_POINT = "ps=345 bar, load=30 %, x=0 mm, leak=0 L/min, T=40 degC"
LEAK_SWEEP = "leak=0:6 L/min:7"
QUICK_LEAK_SWEEP = "leak=0:6 L/min:4"


@dataclass(frozen=True)
class StageTime:
    name: str
    seconds: float


@dataclass(frozen=True)
class DemoResult:
    out: Path
    report: Path
    headline: dict[str, Any]
    stages: list[StageTime] = field(default_factory=list)


def reference_runs(quick: bool, reference: Path = REFERENCE) -> list[Path]:
    """The reference campaign's run files (the quick subset with `quick`)."""
    runs = sorted(reference.glob("run_*.parquet"))
    if quick:
        runs = [r for r in runs if r.stem in QUICK_RUNS]
    return runs


def fit_settings(quick: bool) -> Any:
    """The demo's `Calibrator`: the documented defaults on both cores; `quick` fits 1 s windows."""
    from identification import Calibrator, WindowSpec

    holdout = list(QUICK_HOLDOUT if quick else HOLDOUT)
    if quick:
        return Calibrator(holdout=holdout, window=WindowSpec(lengths_s=(1.0,)), threads=2)
    return Calibrator(holdout=holdout, threads=2)


def run_demo(out: Path, *, quick: bool = False, on_stage: Callable[[str], None] = lambda _: None) -> DemoResult:
    """Run the four stages into `out` and return the headline figures and the path of the PDF."""
    from bench_data.inspection import inspect_to_folder
    from identification import fit_to_folder, read_runs
    from reports import build_report
    from workbench.linear.folder import linearize_to_folder
    from workbench.linear.spec import parse_at, parse_sweep
    from workbench.model.ehsa import default_model
    from workbench.model.parameters import FAULT_NAMES, ParameterSet

    out = Path(out)
    runs = reference_runs(quick)
    stages: list[StageTime] = []

    def stage(name: str, fn: Callable[[], Any]) -> Any:
        on_stage(name)
        start = time.perf_counter()
        value = fn()
        stages.append(StageTime(name, time.perf_counter() - start))
        return value

    # The demo replaces its own earlier stage folders (result folders it wrote); nothing else under `out`.
    inspected = stage("inspect", lambda: inspect_to_folder(runs, out / "inspect", overwrite=True))
    fit = stage("fit", lambda: fit_to_folder(read_runs(runs), fit_settings(quick), out / "fit", inputs=runs,
                                             overwrite=True))
    calibrated = out / "fit" / "calibrated.toml"
    sweep = QUICK_LEAK_SWEEP if quick else LEAK_SWEEP
    lin = stage("linearize", lambda: linearize_to_folder(
        default_model(), ParameterSet.from_toml(calibrated), parse_at(OPERATING_POINT, tuple(FAULT_NAMES)),
        out / "linearize", sweep=parse_sweep(sweep, tuple(FAULT_NAMES)), inputs=[calibrated], overwrite=True,
        config={"at": OPERATING_POINT, "sweep": sweep, "params_file": str(calibrated)},
    ))
    report_path = out / "report.pdf"
    report = stage("report", lambda: build_report(
        [out / "inspect", out / "fit", out / "linearize"], report_path,
    ))
    headline = headline_figures(inspected, fit, lin, report)
    return DemoResult(out=out, report=report_path, headline=headline, stages=stages)


def headline_figures(inspected: list[Any], fit: dict[str, Any], lin: dict[str, Any], report: Any) -> dict:
    """The closing table: one number per stage an engineer would look at first."""
    params = fit.get("parameters", [])
    fits = [v["fit"] for v in fit.get("validation", [])]

    def worst(channel: str) -> float | None:
        values = [f[channel] for f in fits if f.get(channel) is not None]
        return min(values) if values else None

    margins = lin.get("margins", {})
    return {
        "runs inspected": len(inspected),
        "runs valid": sum(r.valid for r in inspected),
        "parameters estimated": len(params),
        "parameters determined": sum(p.get("determination") == "determined" for p in params),
        "worst held-out fit, rod position (%)": worst("rod_position"),
        "worst held-out fit, delta p (%)": worst("delta_p"),
        "pressure gain Kp (bar/mm)": _scaled(lin.get("Kp"), 1e-5 * 1e-3),
        "hydraulic natural frequency (Hz)": _scaled(lin.get("omega_h"), 1 / (2 * 3.141592653589793)),
        "phase margin (deg)": margins.get("phase_deg"),
        "gain margin (dB)": margins.get("gain_db"),
        "requirements passed / failed / open": f"{report.passed} / {report.failed} / {report.open}",
        "verdict": report.verdict,
        "report pages": report.pages,
    }


def _scaled(value: Any, factor: float) -> Any:
    return value * factor if isinstance(value, (int, float)) else value
