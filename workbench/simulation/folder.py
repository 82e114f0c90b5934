"""`simulate_to_folder`: one simulation written as a `simulate` result folder (the function under the command).

The folder holds `signals.parquet` (the outputs), `states.parquet`, `summary.json` (headline figures, the method
and the engine that actually ran, solver statistics) and the response figure; its layout is the one
`reports/SCHEMAS.md` documents.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from workbench.simulation.scenarios import Scenario, segments_summary
from workbench.simulation.simulate import SimulationResult, check_method, simulate


def simulate_to_folder(
    model: Any,
    params: Any,
    scenario: Scenario,
    out: str | Path,
    *,
    method: str = "ida",
    rate: float = 1000.0,
    rtol: float = 1e-6,
    step: float = 2.5e-4,
    config: Mapping[str, Any] | None = None,
    inputs: Iterable[str | Path] = (),
    overwrite: bool = False,
) -> tuple[SimulationResult, dict[str, Any]]:
    """Simulate `model` with `params` (a ParameterSet) under `scenario` and write the result folder `out`.

    Parameters
    ----------
    model, params, scenario
        The built model, its parameter values and the scenario (see `workbench.simulation.simulate`).
    out
        The result folder; checked before anything is computed (`bench_data.results.check_output`).
    method, rate, rtol, step
        Integration method, output rate (Hz), relative tolerance, fixed step (s).
    config
        What produced the inputs (flags, file names), recorded in the manifest beside the settings.
    inputs
        Files the inputs came from, hashed into the manifest.
    overwrite
        Replace an earlier result folder of the workbench at `out`.

    Returns
    -------
    (result, summary)
        The simulation and the summary written to `summary.json`.
    """
    import matplotlib.pyplot as plt

    from bench_data.results import ResultFolder
    from workbench.simulation.report import headline, response_figure

    check_method(method)
    settings = {
        "scenario": scenario.name, "duration_s": scenario.duration, "method": method, "rate_hz": rate,
        "rtol": rtol, "step_s": step, "segments": segments_summary(scenario.segments),
        "parameter_values": params.as_dict(), **dict(config or {}),
    }
    folder = ResultFolder(out, command="simulate", config=settings, inputs=inputs, overwrite=overwrite)
    result = simulate(model, params, scenario, method=method, rate=rate, rtol=rtol, step=step)
    engine = result.stats.get("engine", method)
    summary: dict[str, Any] = {"scenario": scenario.name, **headline(result)}
    with folder as rf:
        if method == "ida" and engine != "sundials-ida":
            rf.warn(f"method 'ida' ran on {engine}: the compiled IDA driver was unavailable")
        rf.write_table("signals", {"time": result.time, **result.outputs})
        rf.write_table("states", {"time": result.time, **result.states})
        method_info = {"integrator": method, "engine": engine, "rtol": rtol if method != "fixed" else None,
                       "step_s": step if method == "fixed" else None, "rate_hz": rate,
                       "inputs": "cubic B-spline through 0.5 ms knots (smoothed steps)"}
        rf.write_summary({
            **summary, "method": method_info, "units": {"time": "s", **result.output_units},
            "solver_stats": dict(result.stats),
            "figures": [{"file": "response", "caption": f"Simulated response, {scenario.name} ({method})"}],
        })
        fig = response_figure(result, f"{scenario.name}: {scenario.description}")
        rf.save_figure(fig, "response")
        plt.close(fig)  # pyplot keeps every figure open otherwise (many simulations in one process)
    return result, summary
