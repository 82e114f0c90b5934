"""`workbench simulate`: one EHSA simulation into a result folder (Parquet signals, summary, figure).

A thin layer over `workbench.simulation.simulate`; all inputs are checked before anything is computed or written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from workbench.cli.common import JSON_OPTION, emit, info, stdout


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate_command)


def simulate_command(
    scenario: Annotated[str, typer.Option("--scenario", help="step, sine, ramp, bench-sequence or "
                                                  "FILE.toml (schema: workbench/simulation/scenarios.py).")],
    out: Annotated[Path, typer.Option("--out", help="Result folder to write.")],
    param: Annotated[list[str] | None, typer.Option("--param", help="NAME=VALUE with its unit, e.g. "
                                                    "'stroke_half=35 mm'.")] = None,
    fault: Annotated[list[str] | None, typer.Option("--fault", help="NAME=SEVERITY, e.g. magnet=0.3, "
                                                    "leakage='20 um'.")] = None,
    params_file: Annotated[Path | None, typer.Option("--params-file", help="Calibrated parameters, TOML.")] = None,
    duration: Annotated[str | None, typer.Option("--duration", help="Length, e.g. 10s (scenario's).")] = None,
    method: Annotated[str, typer.Option("--method", help="ida (default: SUNDIALS IDA on the DAE driven from C, "
                                        "~2x faster than idas; idas without a C compiler), idas (the DAE "
                                        "through casadi.integrator), cvodes (ODE form), fixed (SDIRK2 at "
                                        "--step), scipy-radau, scipy-bdf, scipy-lsoda, scipy-odeint "
                                        "(cross-checks).")] = "ida",
    rate: Annotated[float, typer.Option("--rate", help="Output sample rate, Hz.")] = 1000.0,
    rtol: Annotated[float, typer.Option("--rtol", help="Relative tolerance (variable-step methods).")] = 1e-6,
    step: Annotated[str, typer.Option("--step", help="Step of the fixed-step method.")] = "0.25 ms",
    as_json: bool = JSON_OPTION,
) -> None:
    """Simulate the EHSA under a scenario and write signals.parquet, summary.json and response.svg/png."""
    from workbench.results import ResultFolder
    from workbench.simulation import setup
    from workbench.simulation.report import headline, response_figure
    from workbench.simulation.scenarios import resolve_scenario, segments_summary
    from workbench.simulation.simulate import METHODS, simulate

    if method not in METHODS:
        from bench_data.errors import BadInputError

        raise BadInputError("--method", f"unknown method {method!r} (use {', '.join(METHODS)})")
    length = setup.parse_value(duration, "s", "--duration") if duration is not None else None
    h = setup.parse_value(step, "s", "--step")
    params = setup.parameters_from_cli(param or (), fault or (), params_file)
    scen = resolve_scenario(scenario, length, half_stroke=setup.half_stroke(params))
    info(f"simulating {scen.name} ({scen.duration:g} s) with {method} ...")
    model = setup.default_model()
    result = simulate(model, params, scen, method=method, rate=rate, rtol=rtol, step=h)
    summary: dict[str, Any] = {"scenario": scen.name, **headline(result)}
    config = {
        "scenario": scenario, "duration_s": scen.duration, "method": method, "rate_hz": rate, "rtol": rtol,
        "step_s": h, "params": list(param or ()), "faults": list(fault or ()),
        "params_file": str(params_file) if params_file else None, "segments": segments_summary(scen.segments),
        "parameter_values": params.as_dict(),
    }
    inputs = [p for p in (params_file, Path(scenario) if scenario.endswith(".toml") else None) if p]
    with ResultFolder(out, command="simulate", config=config, inputs=inputs) as rf:
        rf.write_table("signals", {"time": result.time, **result.outputs})
        rf.write_table("states", {"time": result.time, **result.states})
        method_info = {"integrator": result.method, "rtol": rtol if method != "fixed" else None,
                       "step_s": h if method == "fixed" else None, "rate_hz": rate,
                       "inputs": "cubic B-spline through 0.5 ms knots (smoothed steps)"}
        rf.write_summary({
            **summary, "method": method_info, "units": {"time": "s", **result.output_units},
            "solver_stats": dict(result.stats),
            "figures": [{"file": "response", "caption": f"Simulated response, {scen.name} ({result.method})"}],
            "warnings": [f"method {method} unavailable ({result.stats.get('engine')}); ran {result.method}"]
            if result.method != method else [],
        })
        fig = response_figure(result, f"{scen.name}: {scen.description}")
        rf.save_figure(fig, "response")
        import matplotlib.pyplot as plt

        plt.close(fig)  # pyplot keeps every figure open otherwise (many simulations in one process)
    summary["out"] = str(out)
    emit(summary, as_json, _render)


def _render(summary: dict[str, Any]) -> None:
    from rich.table import Table

    table = Table(title=f"simulate {summary['scenario']} -> {summary['out']}", show_header=False)
    for key, value in summary.items():
        if key in ("scenario", "out"):
            continue
        table.add_row(key, f"{value:.6g}" if isinstance(value, float) else str(value))
    stdout.print(table)
