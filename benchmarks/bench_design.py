"""Benchmark: a designed bench test against the seed's standard sequence, on hidden units.

1. `identification.design.design_test` designs, for magnet flux, feedback spring and spool friction (D-optimal,
   the calibration estimating the default ten parameters, the other 48 toleranced parameters and the sensor gains
   considered), a campaign of 4 runs of 16 s (the standard's grid size: 85/100 % supply x 0/60 % load) and
   predicts the posterior std of both.
2. On units drawn with `ParameterSet.draw` (`workbench.virtual_bench.units.draw_unit`, seeds `UNIT_SEEDS`, used
   nowhere else) the designed campaign (its `designed_campaign.toml` through `bench generate`'s function) and the
   standard one of the same runs and duration are generated at 500 Hz, and both are calibrated with the same
   `Calibrator` (default parameters, tolerance prior, closed loop, the whole record after the hold at zero in
   one pass, covariance from the fixed-step sensitivities); the actual 95 % intervals of the three parameters
   are compared (target: designed >= 2x narrower) and checked against the truth.

Small on purpose (2 units, 4 fits of ~40 s of records each); run with `nice`. Intermediate results are kept in
`out/bench-design/` (a rerun reuses them; delete the folder to start again). `run()` returns a Markdown section;
`python -m benchmarks.bench_design [--unit SEED]` prints it (with `--unit`: that unit's campaigns and fits only).
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
WORK = ROOT / "out" / "bench-design"
UNIT_SEEDS = (914001, 914002)  # hidden units: drawn here only
PARAMETERS = ("magnet_flux", "feedback_spring_stiffness", "spool_coulomb_friction")
RUN_S = 16.0
PRESSURES = (0.85, 1.0)
LOADS = (0.0, 0.6)
RATE = 500.0
Z95 = 1.959963984540054


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def design():
    """The design (cached in WORK/design as a result folder, and its TestDesign as design.json)."""
    from identification.design import design_summary, design_test, design_to_folder

    folder = WORK / "design"
    if (folder / "summary.json").is_file():
        timing = json.loads((WORK / "design-time.json").read_text())
        return json.loads((folder / "summary.json").read_text()), timing
    WORK.mkdir(parents=True, exist_ok=True)
    c0, w0 = _cpu(), time.perf_counter()
    d = design_test(PARAMETERS, run_duration=RUN_S, pressures=PRESSURES, loads=LOADS, seed=0, log=print)
    timing = {"cpu_s": _cpu() - c0, "wall_s": time.perf_counter() - w0, "load": os.getloadavg()[0]}
    design_to_folder(d, folder, overwrite=True)
    (WORK / "design-time.json").write_text(json.dumps(timing))
    return design_summary(d), timing


def unit_study(seed: int, which: tuple[str, ...] = ("standard", "designed")) -> dict:
    """Generate and calibrate the standard and the designed campaign of one hidden unit (cached)."""
    from identification import Calibrator, WindowSpec, read_runs, run_files
    from workbench.virtual_bench.campaign import CampaignConfig, generate_campaign
    from workbench.virtual_bench.config import load_campaign_config
    from workbench.virtual_bench.units import draw_unit

    unit = draw_unit(seed)
    out = {}
    for name in which:
        cache = WORK / f"fit-{name}-{seed}.json"
        if cache.is_file():
            out[name] = json.loads(cache.read_text())
            continue
        if name == "standard":
            config, P, L = CampaignConfig(), PRESSURES, LOADS
        else:
            summary, _ = design()
            config = load_campaign_config(WORK / "design" / "designed_campaign.toml")
            P = [p / 100 for p in summary["designed"]["pressures_percent"]]
            L = [f / 100 for f in summary["designed"]["loads_percent"]]
        config = config.replace(acquisition=config.acquisition.replace(sample_rate=RATE))
        folder = WORK / f"campaign-{name}-{seed}"
        c0, w0 = _cpu(), time.perf_counter()
        generate_campaign(unit, folder, pressures=P, loads=L, leakages=[0.0], duration=RUN_S, seed=seed,
                          workers=1, config=config, overwrite=True)
        gen = {"cpu_s": _cpu() - c0, "wall_s": time.perf_counter() - w0}
        # the whole record after the hold at zero in one pass, the final covariance from the fixed-step
        # engine's sensitivities (accurate_steps=0): the cheapest fit that uses all the data, for both campaigns
        cal = Calibrator(stages=(), map_prior=True, accurate_steps=0,
                         window=WindowSpec(lengths_s=(None,), stagger=False))
        c0, w0 = _cpu(), time.perf_counter()
        cal.fit(read_runs(run_files([folder])))
        fit = {"cpu_s": _cpu() - c0, "wall_s": time.perf_counter() - w0, "load": os.getloadavg()[0]}
        params = {}
        for p in cal.parameters_:
            truth = float(unit.params[p.name])
            params[p.name] = {"estimate": p.estimate, "ci95_low": p.ci95_low, "ci95_high": p.ci95_high,
                              "std_tolerances": (p.std or float("nan")) / p.sigma, "truth": truth,
                              "error_tolerances": (p.estimate - truth) / p.sigma,
                              "covered": bool(p.ci95_low <= truth <= p.ci95_high)}
        out[name] = {"generate": gen, "fit": fit, "parameters": params, "hac_lag": cal.result_.hac_lag}
        cache.write_text(json.dumps(out[name], indent=1))
    return out


def _cached(seed: int) -> dict:
    return {n: json.loads(f.read_text()) for n in ("standard", "designed")
            if (f := WORK / f"fit-{n}-{seed}.json").is_file()}


def run() -> str:
    """The section; with BENCH_DESIGN_CACHED=1 only what `out/bench-design` already holds (a fit not yet done
    is reported as missing instead of computed)."""
    summary, timing = design()
    cached = os.environ.get("BENCH_DESIGN_CACHED") == "1"
    results = {s: (_cached(s) if cached else unit_study(s)) for s in UNIT_SEEDS}
    d, s = summary["designed"], summary["standard"]
    lines = [
        "## Designed bench test vs the seed's standard sequence (`workbench design-test`)",
        "",
        f"Design: D-optimal for {', '.join(PARAMETERS)}; {summary['runs']} runs of {RUN_S:g} s "
        f"({summary['sequence_budget_s']:g} s of sequence after the {summary['lead_in_s']:g} s lead-in). "
        f"Standard: supply {s['pressures_percent']} % x load {s['loads_percent']} %, the bench-sequence block. "
        f"Designed: supply {d['pressures_percent']} % x load {d['loads_percent']} %, elements "
        f"{', '.join(d['elements'])}. Design time {timing['cpu_s']:.0f} s CPU, {timing['wall_s']:.0f} s wall "
        f"(load average {timing['load']:.1f} on 2 cores).",
        "",
        "Predicted posterior std (production tolerances) and 95 % half-width ratio standard/designed:",
        "",
        "| parameter | standard | designed | predicted narrowing |",
        "|---|---:|---:|---:|",
    ]
    for p in PARAMETERS:
        lines.append(f"| {p} | {s['parameters'][p]['std_tolerances']:.3g} | "
                     f"{d['parameters'][p]['std_tolerances']:.3g} | {summary['predicted_narrowing'][p]:.2f}x |")
    lines += ["", "Actual 95 % intervals after calibration of each campaign (hidden units; width in production "
              "tolerances, error = estimate - truth in tolerances, covered = truth inside):", "",
              "| unit | parameter | standard width | designed width | narrowing | standard error / covered | "
              "designed error / covered |", "|---|---|---:|---:|---:|---|---|"]
    ratios = {p: [] for p in PARAMETERS}
    for seed, res in results.items():
        if set(res) != {"standard", "designed"}:
            lines.append(f"| {seed} | (fits done: {', '.join(res) or 'none'}; the comparison is missing) "
                         "| | | | | |")
            continue
        for p in PARAMETERS:
            a, b = res["standard"]["parameters"][p], res["designed"]["parameters"][p]
            sig_a = 2 * Z95 * a["std_tolerances"]
            sig_b = 2 * Z95 * b["std_tolerances"]
            ratios[p].append(sig_a / sig_b)
            lines.append(f"| {seed} | {p} | {sig_a:.3g} | {sig_b:.3g} | {sig_a / sig_b:.2f}x | "
                         f"{a['error_tolerances']:+.2f} / {'yes' if a['covered'] else 'NO'} | "
                         f"{b['error_tolerances']:+.2f} / {'yes' if b['covered'] else 'NO'} |")
    if not all(ratios.values()):
        return "\n".join(lines) + "\n"
    lines += ["", "Narrowing, geometric mean over the units: " + ", ".join(
        f"{p} {float(np.exp(np.mean(np.log(v)))):.2f}x" for p, v in ratios.items())
        + f" (target >= 2x: {'met' if all(min(v) >= 2 for v in ratios.values()) else 'NOT met'} for every unit "
          "and parameter).", ""]
    fits = [(r[k]["fit"]["cpu_s"], r[k]["fit"]["wall_s"], r[k]["fit"]["load"]) for r in results.values()
            for k in ("standard", "designed")]
    lines.append("Fit times: " + "; ".join(f"{c:.0f} s CPU / {w:.0f} s wall (load {ld:.1f})" for c, w, ld in fits)
                 + ".")
    lines.append("")
    lines.append("All ten estimated parameters, actual posterior std in tolerances (standard -> designed), unit "
                 f"{UNIT_SEEDS[0]}: " + ", ".join(
                     f"{n} {results[UNIT_SEEDS[0]]['standard']['parameters'][n]['std_tolerances']:.2f} -> "
                     f"{results[UNIT_SEEDS[0]]['designed']['parameters'][n]['std_tolerances']:.2f}"
                     for n in results[UNIT_SEEDS[0]]["standard"]["parameters"]) + ".")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--unit":  # --unit SEED [standard|designed]
        print(json.dumps(unit_study(int(sys.argv[2]), tuple(sys.argv[3:]) or ("standard", "designed")), indent=1))
    else:
        print(run())
