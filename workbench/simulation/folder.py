"""`simulate_to_folder`: one simulation written as a `simulate` result folder (the function under the command).

The folder holds `signals.parquet` (the bench channels; every output with `signals="all"`), `states.parquet`
(with `signals="all"`), `summary.json` (headline figures, the method
and the engine that actually ran, solver statistics) and the response figure; its layout is the one
`reports/SCHEMAS.md` documents.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from bench_data.channels import CHANNELS
from bench_data.errors import BadInputError
from workbench.simulation.scenarios import Scenario, segments_summary
from workbench.simulation.simulate import SimulationResult, check_method, simulate

#: What `signals="bench"` keeps in signals.parquet: the bench channels of the `BenchRun` vocabulary.
BENCH_SIGNALS = frozenset(CHANNELS)
SIGNAL_CHOICES = ("bench", "all")


def check_signals(signals: str) -> None:
    """`BadInputError` naming `signals` unless it is "bench" or "all"."""
    if signals not in SIGNAL_CHOICES:
        raise BadInputError("signals", f"must be bench or all, got {signals!r}")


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
    signals: str = "bench",
    notes: Iterable[str] = (),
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
    signals
        "bench" (default): `signals.parquet` holds the bench channels the model outputs (the `BenchRun`
        vocabulary); "all": every model output, and `states.parquet` the states. Float64, zstd-compressed, the
        SI unit of each column in its field metadata.
    notes
        Lines recorded in the summary under `notes` (e.g. the leakage conversion echoed by the command).

    Returns
    -------
    (result, summary)
        The simulation and the summary written to `summary.json`.
    """
    import matplotlib.pyplot as plt

    from bench_data.results import ResultFolder
    from workbench.simulation.report import headline, response_figure

    check_method(method)
    check_signals(signals)
    settings = {
        "scenario": scenario.name, "duration_s": scenario.duration, "method": method, "rate_hz": rate,
        "rtol": rtol, "step_s": step, "segments": segments_summary(scenario.segments),
        "signals": signals, "parameter_values": params.as_dict(), **dict(config or {}),
    }
    folder = ResultFolder(out, command="simulate", config=settings, inputs=inputs, overwrite=overwrite)
    result = simulate(model, params, scenario, method=method, rate=rate, rtol=rtol, step=step)
    engine = result.stats.get("engine", method)
    summary: dict[str, Any] = {"scenario": scenario.name, **headline(result)}
    with folder as rf:
        if method == "ida" and engine != "sundials-ida":
            rf.warn(f"method 'ida' ran on {engine}: the compiled IDA driver was unavailable")
        units = {"time": "s", **result.output_units}
        kept = {n: v for n, v in result.outputs.items() if signals == "all" or n in BENCH_SIGNALS}
        rf.write_table("signals", {"time": result.time, **kept}, units=units, compression="zstd")
        if signals == "all":
            rf.write_table("states", {"time": result.time, **result.states}, compression="zstd")
        method_info = {"integrator": method, "engine": engine, "rtol": rtol if method != "fixed" else None,
                       "step_s": step if method == "fixed" else None, "rate_hz": rate,
                       "inputs": "cubic B-spline through 0.5 ms knots (smoothed steps)"}
        rf.write_summary({
            **summary, "method": method_info, "units": {k: units[k] for k in ("time", *kept) if k in units},
            "signals": signals, "notes": list(notes),
            "solver_stats": dict(result.stats),
            "figures": [{"file": "response", "caption": f"Simulated response, {scenario.name} ({method})"}],
        })
        fig = response_figure(result, f"{scenario.name}: {scenario.description}")
        rf.save_figure(fig, "response")
        plt.close(fig)  # pyplot keeps every figure open otherwise (many simulations in one process)
    return result, summary
