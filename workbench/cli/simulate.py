"""`workbench simulate`: one EHSA simulation into a result folder (Parquet signals, summary, figure).

A thin layer over `workbench.simulation.simulate`; all inputs are checked before anything is computed or written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from workbench.cli.common import JSON_OPTION, OverwriteOption, emit, info, stdout


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate_command)


def simulate_command(
    scenario: Annotated[str, typer.Option("--scenario", help="step, sine, ramp, bench-sequence or "
                                                  "FILE.toml (schema: workbench/simulation/scenarios.py).")],
    out: Annotated[Path, typer.Option("--out", help="Result folder to write.")],
    param: Annotated[list[str] | None, typer.Option("--param", help="NAME=VALUE with its unit, e.g. "
                                                    "'stroke_half=35 mm'.")] = None,
    fault: Annotated[list[str] | None, typer.Option("--fault", help="NAME=SEVERITY, e.g. magnet=0.3; a leakage "
                                                    "as a seal gap or a flow: leakage='20 um', "
                                                    "leakage='3.03 L/min' (at 270 bar), "
                                                    "leakage='3 L/min @ 200 bar'.")] = None,
    params_file: Annotated[Path | None, typer.Option("--params-file", help="Calibrated parameters, TOML.")] = None,
    duration: Annotated[str | None, typer.Option("--duration", help="Length, e.g. 10s (scenario's).")] = None,
    method: Annotated[str, typer.Option("--method", help="ida (default: SUNDIALS IDA on the DAE driven from C, "
                                        "the fastest; idas without a C compiler), idas (the DAE "
                                        "through casadi.integrator), cvodes (ODE form), fixed (SDIRK2 at "
                                        "--step), scipy-radau, scipy-bdf, scipy-lsoda, scipy-odeint "
                                        "(cross-checks).")] = "ida",
    rate: Annotated[float, typer.Option("--rate", help="Output sample rate, Hz.")] = 1000.0,
    rtol: Annotated[float, typer.Option("--rtol", help="Relative tolerance (variable-step methods).")] = 1e-6,
    step: Annotated[str, typer.Option("--step", help="Step of the fixed-step method.")] = "0.25 ms",
    signals: Annotated[str, typer.Option("--signals", metavar="bench|all", help="bench: the bench channels in "
                                         "signals.parquet (a 60 s run at 1 kHz is about 5 MB); all: every model "
                                         "output and states.parquet too.")] = "bench",
    overwrite: OverwriteOption = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Simulate the EHSA under a scenario and write signals.parquet, summary.json and response.svg/png."""
    from bench_data.errors import BadInputError
    from bench_data.units import parse_quantity
    from workbench.cli.words import parameters_from_cli, set_by_cli
    from workbench.model.calibrated import calibration_statement
    from workbench.model.ehsa import default_model
    from workbench.simulation.folder import check_signals, simulate_to_folder
    from workbench.simulation.scenarios import half_stroke, resolve_scenario, scenario_leakage
    from workbench.simulation.simulate import check_method, check_sizes

    check_method(method)
    check_signals(signals)
    length = parse_quantity(duration, "s", "duration") if duration is not None else None
    h = parse_quantity(step, "s", "step")
    sizing = parameters_from_cli(param or (), (), params_file)  # the stroke sizes the built-in scenarios
    scen = resolve_scenario(scenario, length, half_stroke=half_stroke(sizing))
    notes: list[str] = []  # a leakage is converted at the scenario's oil temperature and echoed once
    params = parameters_from_cli(param or (), fault or (), params_file, temperature=scen.oil_temperature,
                                 echo=notes.append)
    level = scenario_leakage(scen, params, where=f"{scenario}: leakage")
    if level is not None:
        if "h_leak" in set_by_cli(param or (), fault or (), params):
            raise BadInputError(f"{scenario}: leakage", "the scenario file sets the seal's leakage; drop "
                                "--fault leakage / --param h_leak or the file's key")
        params = params.replace(h_leak=level.gap)
        notes.append(f"{scenario}: {level.describe()}")
    check_sizes(scen.duration, rate, h, rtol)  # before the model is built
    config = {"scenario_arg": scenario, "params": list(param or ()), "faults": list(fault or ()),
              "params_file": str(params_file) if params_file else None}
    if (used := calibration_statement(params_file)) is not None:  # which values are calibrated, which nominal
        notes.append(used.text)
        config["calibration"] = used.to_dict()
    inputs = [p for p in (params_file, Path(scenario) if scenario.endswith(".toml") else None) if p]
    for note in notes:
        info(note)
    info(f"simulating {scen.name} ({scen.duration:g} s) with {method} ...")
    _, summary = simulate_to_folder(default_model(), params, scen, out, method=method, rate=rate, rtol=rtol,
                                    step=h, config=config, inputs=inputs, overwrite=overwrite, signals=signals,
                                    notes=notes)
    summary["out"] = str(out)
    summary["signals_file_MB"] = round((Path(out) / "signals.parquet").stat().st_size / 1e6, 3)
    emit(summary, as_json, _render)


def _render(summary: dict[str, Any]) -> None:
    from rich.table import Table

    table = Table(title=f"simulate {summary['scenario']} -> {summary['out']}", show_header=False)
    for key, value in summary.items():
        if key in ("scenario", "out"):
            continue
        table.add_row(key, f"{value:.6g}" if isinstance(value, float) else str(value))
    stdout.print(table)
