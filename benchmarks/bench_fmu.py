"""Benchmark: building the EHSA FMU (`workbench.fmu.export_fmu`) and simulating it under FMPy.

Build time split into the DaeBuilder, CasADi's export, gcc and packing. Simulation speed on the 1 s, 1 Hz sine
of the checks (EHSA A alone): FMPy's own `simulate_fmu` (CVode, model exchange, 1 ms output interval), the FMU
through FMPy's FMI 3 calls integrated by scipy Radau with continuous inputs (the driver of the checks), and
`workbench.simulation.simulate` (IDA on the DAE) on the same inputs for scale. One run each (the machine is
shared): the figures carry the load average of the moment.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path


def run() -> str:
    from workbench.fmu import checks
    from workbench.fmu.export import export_fmu, fmu_model
    from workbench.model.parameters import ParameterSet
    from workbench.simulation.simulate import simulate

    params = ParameterSet.nominal()
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        result = export_fmu(params, Path(tmp) / "unit.fmu")
        size_kb = result.path.stat().st_size / 1024
        sine = checks.check_scenarios(params)["sine"]
        jobs = [checks.fmpy_job(result.path, sine, output=list(checks.COMPARED_SIGNALS), driver=d, rtol=rtol)
                for d, rtol in (("fmpy-cvode", 1e-6), ("continuous", checks.FMU_RTOL))]
        (_, wall_cvode), (_, wall_cont) = checks.run_fmpy(jobs)
        cvode_err = checks.compare_scenarios(result.path, params, {"sine": sine}, driver="fmpy-cvode")
        t0 = time.perf_counter()
        simulate(fmu_model(False), params, sine, rtol=1e-6)
        wall_ref = time.perf_counter() - t0
    t = result.times_s
    dur = sine.duration
    rows = [
        f"| build: DaeBuilder (explicit ODE, 8 unrolled Newton steps) | {t['build_dae_s']:.2f} s |",
        f"| build: CasADi export_fmu (C sources) | {t['export_s']:.2f} s |",
        f"| build: gcc -O1 (shared library) | {t['compile_s']:.1f} s |",
        f"| build: model description fix-up + zip | {t['pack_s']:.2f} s |",
        f"| build: total | {t['total_s']:.1f} s ({size_kb:.0f} kB FMU) |",
        f"| FMPy simulate_fmu, CVode rtol 1e-6, 1 ms output | {wall_cvode:.2f} s "
        f"({dur / wall_cvode:.2f}x real time) |",
        f"| FMU via FMPy FMI 3 calls + scipy Radau rtol {checks.FMU_RTOL:g} | {wall_cont:.2f} s "
        f"({dur / wall_cont:.2f}x real time) |",
        f"| workbench simulate (IDA, rtol 1e-6), same inputs | {wall_ref:.2f} s "
        f"({dur / wall_ref:.1f}x real time) |",
    ]
    worst = max(cvode_err["sine"]["errors"].values())
    return "\n".join([
        "## FMU export and FMPy simulation (`bench_fmu`)",
        "",
        f"EHSA A alone, nominal parameters, {result.n_states} states, {result.n_outputs} outputs, "
        f"{result.n_parameters} tunable parameters; 1 s of the 1 Hz sine of the checks. One run each, load "
        f"average {load:.1f} on the shared machine when it started.",
        "",
        "| step | time |",
        "|---|---:|",
        *rows,
        "",
        f"FMPy's `simulate_fmu` holds model-exchange inputs over each output interval (its CVode right-hand side "
        f"does not apply them, fmpy 0.3.32): on this sine its worst error against `simulate` is {worst:.1e} of "
        "the signal range (rod, spool, p1, p2), on the 5 ms step far more (spool ~0.7 of its range, measured), "
        "which is why the checks drive the FMU with continuous inputs.",
        "",
    ])
