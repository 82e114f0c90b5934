"""Example result folders that follow reports/SCHEMAS.md, for the tests and the rendered pages in docs/.

The bench-inspect folder is the real inspection of the shipped sample runs (`bench_data/samples/runs`). The fit
and linearize folders are stand-ins with plausible numbers for one unit, written through the real
`ResultFolder` until `workbench fit` and `workbench linearize` write their own; they mark themselves with
`"example": true` in their configuration. Set SOURCE_DATE_EPOCH (e.g. `CREATED`) for fixed manifest dates.

    python tests/report_examples.py docs/   # re-render docs/report-<section>.png, one page per section kind
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench_data.results import ResultFolder

CREATED = "1767225600"  # SOURCE_DATE_EPOCH of 2026-01-01T00:00:00Z: manifests get a fixed `created`

#: The shipped sample runs of `bench_data/samples/runs` (one unit: EHSA-A350-P, SN-0042).
SAMPLES = Path(__file__).resolve().parents[1] / "bench_data" / "samples" / "runs"
UNIT = {"part_number": "EHSA-A350-P", "serial_number": "SN-0042"}
#: test id, supply fraction, load fraction, leakage (m^3/s) of the sample runs; T02 and T04 are held out.
RUNS = [("T01-nominal", 1.0, 0.0, 0.0), ("T02-supply90", 0.9, 0.0, 0.0), ("T03-load30", 1.0, 0.3, 0.0),
        ("T04-load60", 1.0, 0.6, 0.0), ("T05-leak", 1.0, 0.0, 5.05e-5), ("T06-step", 0.85, 0.0, 0.0),
        ("T07-waveform", 1.0, 0.0, 5.05e-5)]
HOLDOUT = ("T02-supply90", "T04-load60")


def _line_figure(rf: ResultFolder, name: str, title: str, kind: str = "overlay") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.linspace(0, 2, 400)
    fig, ax = plt.subplots(figsize=(6, 2.6))
    if kind == "bode":
        w = np.logspace(0, 3, 200)
        ax.semilogx(w, 20 * np.log10(1 / np.abs(1 + 1j * w / 60)), label="|G| dB")
        ax.set_xlabel("frequency (rad/s)")
    else:
        measured = 5 * np.sin(2 * np.pi * t)
        ax.plot(t, measured, label="measured")
        ax.plot(t, 0.98 * measured, "--", label="model")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("rod position (mm)")
    ax.set_title(title)
    ax.legend()
    rf.save_figure(fig, name)
    plt.close(fig)


def sample_files() -> list[Path]:
    return sorted(p for p in SAMPLES.iterdir() if p.suffix != ".toml")


def make_bench_inspect(out: Path, files: list[Path] | None = None) -> Path:
    """What `workbench bench inspect --out` is to write: the real inspection of each file (SCHEMAS.md)."""
    from bench_data.inspection import inspect_file

    files = sample_files() if files is None else files
    reports = [inspect_file(p).to_dict() for p in files]
    with ResultFolder(out, command="bench inspect", kind="bench-inspect", inputs=files,
                      config={"files": [str(f) for f in files]}) as rf:
        rf.write_summary({"runs": reports, "valid": all(r["valid"] for r in reports)})
    return out


PARAMS = [
    # name, unit, nominal, estimate, half CI, tolerance half band, determined (False: not determined)
    ("valve_discharge_coefficient", "-", 0.61, 0.603, 0.004, 0.03, True),
    ("spool_underlap", "m", 5e-6, 5.6e-6, 0.3e-6, 2e-6, True),
    ("bulk_modulus", "Pa", 1.4e9, 1.32e9, 0.04e9, 0.2e9, True),
    ("viscous_friction", "N s/m", 2.0e4, 2.3e4, 0.1e4, 0.5e4, True),
    ("coulomb_friction", "N", 800.0, 760.0, 40.0, 200.0, True),
    ("leak_gap_height", "m", 3e-6, 3.2e-6, 0.2e-6, 1e-6, True),
    ("air_fraction", "-", 0.005, 0.005, None, 0.004, False),
]


def make_fit(out: Path, *, param_out_of_band: bool = False, low_fit: bool = False, figures: bool = True) -> Path:
    """A calibration of the sample unit; `param_out_of_band` puts viscous friction 40 % of a half band outside
    its tolerance band, `low_fit` drops the second held-out run's rod-position fit to 93.4 %."""
    params = []
    for name, unit, nominal, est, half_ci, half_tol, ident in PARAMS:
        if param_out_of_band and name == "viscous_friction":
            est = nominal + 1.4 * half_tol
        prior_std = half_tol / 3.0  # the band is nominal -/+ 3 sigma (SCHEMAS.md)
        std = half_ci / 1.96 if half_ci else prior_std
        ratio = std / prior_std
        verdict = "determined" if ratio <= 0.5 else "not determined" if ratio >= 0.9 else "partly determined"
        params.append({
            "name": name, "unit": unit, "nominal": nominal, "estimate": est, "ci95_low": est - 1.96 * std,
            "ci95_high": est + 1.96 * std, "tolerance_low": nominal - half_tol,
            "tolerance_high": nominal + half_tol,
            "bound_low": nominal - 4 * prior_std, "bound_high": nominal + 4 * prior_std, "std": std,
            "prior_std": prior_std, "std_ratio": ratio, "data_share": 1.0 - ratio**2,
            "determination": verdict if ident else "not determined",
            "determination_reason": f"posterior std {ratio:.2f} of the production tolerance", "at_bound": False,
            "used_value": est if ident else nominal,
        })
    names = [p[0] for p in PARAMS[:-1]]
    n = len(names)
    corr = np.eye(n) + 0.0
    corr[0, 1] = corr[1, 0] = -0.62
    corr[2, 5] = corr[5, 2] = 0.48
    summary = {
        "unit": UNIT,
        "parameters": params,
        "validation": [
            {"run": HOLDOUT[0], "fit": {"rod_position": 97.8, "delta_p": 93.1, "spool_position": 95.2}},
            {"run": HOLDOUT[1], "fit": {"rod_position": 93.4 if low_fit else 96.6, "delta_p": 91.7,
                                        "spool_position": 94.8}},
        ],
        "runs": [{"id": ident, "role": "holdout" if ident in HOLDOUT else "fit",
                  "supply_fraction": s, "load_fraction": ld, "leakage_setting": lk}
                 for ident, s, ld, lk in RUNS],
        "solver": {"name": "ipopt", "status": "Solve_Succeeded", "converged": True, "iterations": 23,
                   "cost": 1.234e-3,
                   "warnings": ["coloured residuals on T03-load30: interval inflation factor 1.8"]},
        "identifiability": {"rank": 6, "n_parameters": 7, "condition_number": 3.1e4},
        "leakage": [{"run": "T05-leak", "estimated_flow_270bar": 3.09 / 60000, "flowmeter": 3.03 / 60000,
                     "leak_coefficient": 1.2e-12}],
        "method": {"estimator": "Gauss-Newton least squares, exact sensitivities", "solver": "ipopt",
                   "integrator": "cvodes", "rtol": 1e-6, "stages": ["servo-valve", "actuator", "closed loop"]},
        "correlation": "correlation.parquet",
        "figures": [{"file": f"overlay_{run}", "caption": f"Held-out run {run}: measured vs calibrated model"}
                    for run in HOLDOUT],
    }
    files = sample_files()
    config = {"params": names, "holdout": list(HOLDOUT), "map": False, "example": True}
    with ResultFolder(out, command="fit", config=config, inputs=files) as rf:
        rf.write_summary(summary)
        rf.write_table("correlation", {"parameter": names, **{nm: corr[:, j] for j, nm in enumerate(names)}})
        for run in HOLDOUT if figures else ():
            _line_figure(rf, f"overlay_{run}", f"{run} rod position")
        rf.file("solver.log").write_text("\n".join(f"iter {k:3d}  cost {10 ** (-k / 8):.3e}" for k in range(80)) +
                                          "\nEXIT: Optimal Solution Found.\n", encoding="utf-8")
    return out


def make_linearize(out: Path, *, phase_margin: float = 58.3, gain_inf: bool = False, figures: bool = True) -> Path:
    """A linear analysis at 345 bar and 30 % load with a leakage sweep 0-3 L/min; the phase margin falls by
    1 deg per sweep point from `phase_margin`."""
    leaks = [0.0, 1 / 60000, 2 / 60000, 3 / 60000]
    sweep = []
    for k, leak in enumerate(leaks):
        kc = 2.0e-11 + leak / 2.7e7
        sweep.append({"value": leak, "Kq": 1.9, "Kc": kc, "Kp": 1.9 / kc, "omega_h": 310.0 - 4 * k,
                      "zeta_h": 0.12 + 0.03 * k,
                      "margins": {"gain_db": 14.2 - 0.4 * k, "phase_deg": phase_margin - k},
                      "feature": kc / 1.9 * 1e10})
    summary = {
        "operating_point": {"supply_pressure": 3.45e7, "load_fraction": 0.3, "rod_position": 0.0, "leakage": 0.0,
                            "oil_temperature": 313.15},
        "Kq": 1.9, "Kc": 2.0e-11, "Kp": 9.5e10, "omega_h": 310.0, "zeta_h": 0.12,
        "margins": {"gain_db": "inf" if gain_inf else 14.2, "phase_deg": phase_margin,
                    "gain_crossover_rad_s": 62.0, "phase_crossover_rad_s": 290.0},
        "poles": [{"re": -37.2, "im": 307.8}, {"re": -37.2, "im": -307.8}, {"re": -58.0, "im": 0.0}],
        "sweep_variable": "leakage", "sweep_unit": "m^3/s", "sweep": sweep,
        "figures": [{"file": "bode", "caption": "Bode diagram, command to rod position"}],
    }
    config = {"at": "ps=345 bar, load=30 %", "sweep": "leak=0:3 L/min:4", "example": True}
    with ResultFolder(out, command="linearize", config=config) as rf:
        rf.write_summary(summary)
        if figures:
            _line_figure(rf, "bode", "Bode", kind="bode")
    return out


def make_other(out: Path) -> Path:
    """A folder of a kind no section handles yet (shown under "Other results")."""
    config = {"design": "lhs", "points": 16, "example": True}
    with ResultFolder(out, command="doe", kind="doe", config=config) as rf:
        rf.write_summary({"design": "latin hypercube", "points": 16, "max_pressure_gain_sensitivity": 0.42})
    return out


#: Section kind -> a phrase found on the page that shows it (for picking the page to keep in docs/).
PAGE_MARKERS = {
    "cover": "Item serial number", "control": "Document control", "contents": "Contents",
    "abbreviations": "Abbreviations", "summary_sheet": "Summary sheet", "scope": "Scope and documents",
    "configuration": "Configuration and traceability", "method": "Method and test matrix",
    "results": "Results versus requirements", "bench": "Bench data", "simulation": "Simulation",
    "calibration": "Calibration", "linear": "Linear analysis", "generic": "Other results",
    "deviations": "Deviations and anomalies", "conclusions": "Conclusions", "data_index": "Data index",
    "config_listing": "Configuration listing",
}


def render_docs_pages(
    docs: Path, simulate_dir: Path | None = None, linearize_dir: Path | None = None
) -> list[Path]:
    """Render the example report and keep the first page of each section kind as docs/report-<kind>.png.

    `simulate_dir` / `linearize_dir`: folders written by `workbench simulate` / `workbench linearize` to show
    (instead of no simulation and the stand-in linear analysis)."""
    import re
    import subprocess

    from reports import ReportMeta, Signatory, build_report

    docs.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ehsa-docs-") as tmp:
        root = Path(tmp)
        os.environ.setdefault("SOURCE_DATE_EPOCH", CREATED)
        folders = [make_bench_inspect(root / "inspect"), make_fit(root / "fit", param_out_of_band=True),
                   linearize_dir or make_linearize(root / "lin"), make_other(root / "doe")]
        if simulate_dir is not None:
            folders.insert(1, simulate_dir)
        meta = ReportMeta(doc_number="EHSA-TR-0042", revision="A",
                          prepared=Signatory("A. Tester", "Test engineer"))
        build_report(folders, root / "report.pdf", meta=meta)
        subprocess.run(["pdftoppm", "-png", "-r", "90", str(root / "report.pdf"), str(root / "page")], check=True)
        pages = sorted(root.glob("page-*.png"))
        texts = subprocess.run(["pdftotext", "-layout", str(root / "report.pdf"), "-"], check=True,
                               capture_output=True, text=True).stdout.split("\f")
        written = []
        for kind, marker in PAGE_MARKERS.items():
            pattern = re.compile(rf"^\s*(?:[0-9A-Z]+\s+)?{re.escape(marker)}\s*$", re.M)
            index = 0 if kind == "cover" else next(
                (i for i, text in enumerate(texts[1:], 1) if pattern.search(text)), None)
            if index is None:
                continue
            target = docs / f"report-{kind.replace('_', '-')}.png"
            _save_small_png(pages[index], target)
            written.append(target)
    return written


def _save_small_png(source: Path, target: Path) -> None:
    """A palette PNG (a few tens of kB) of a rendered page."""
    from PIL import Image

    with Image.open(source) as image:
        image.convert("RGB").quantize(colors=64).save(target, optimize=True)


if __name__ == "__main__":  # python -m reports.examples [DOCS_DIR [SIMULATE_DIR [LINEARIZE_DIR]]]
    given = [Path(a) for a in sys.argv[1:4]] + [None] * 3
    for path in render_docs_pages(given[0] or Path("docs"), given[1], given[2]):
        print(path)
