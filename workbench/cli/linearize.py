"""`workbench linearize`: trim the EHSA model at an operating point, linearise it and analyse the servo loop.

A thin layer over `workbench.linear`: `--at` and `--sweep` are parsed (and the parameter file read) before any
model is built, so bad input costs nothing and writes nothing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from workbench.cli.common import JSON_OPTION, OverwriteOption, emit, info, stdout

DEFAULT_AT = "ps=345 bar, load=30 %, x=0 mm, T=40 degC"


def register(app: typer.Typer) -> None:
    app.command("linearize")(linearize_command)


def linearize_command(
    out: Annotated[Path, typer.Option("--out", help="Result folder to write.")],
    at: Annotated[str, typer.Option("--at", help="Operating point: ps, pr (absolute pressures), load (% of "
                                    "stall or N), x (rod position), leak (L/min at 270 bar, or a seal gap in "
                                    "um), T (oil temperature) and fault parameters, e.g. "
                                    "'ps=345 bar, load=30 %, x=0 mm, leak=0 L/min, T=40 degC'.")] = DEFAULT_AT,
    sweep: Annotated[str | None, typer.Option("--sweep", help="KEY=START:STOP UNIT:COUNT, e.g. "
                                              "'leak=0:6 L/min:13'.")] = None,
    params_file: Annotated[Path | None, typer.Option("--params-file", help="Calibrated parameters, TOML.")] = None,
    covariance_from: Annotated[Path | None, typer.Option(
        "--covariance-from", help="Fit result folder whose posterior covariance is propagated to Kp, omega_h, "
        "zeta_h and the margins (value ± U95).")] = None,
    overwrite: OverwriteOption = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Trim, linearise and analyse: Kq, Kc, Kp, omega_h, zeta_h, margins, bandwidth, the leakage feature."""
    from bench_data.results import check_output
    from workbench.linear.folder import linearize_to_folder
    from workbench.linear.spec import parse_at, parse_sweep
    from workbench.model.ehsa import default_model
    from workbench.model.parameters import FAULT_NAMES, ParameterSet

    op = parse_at(at, tuple(FAULT_NAMES))
    spec = parse_sweep(sweep, tuple(FAULT_NAMES)) if sweep else None
    params = ParameterSet.from_toml(params_file) if params_file is not None else ParameterSet.nominal()
    inputs = [params_file] if params_file else []
    cov = None
    if covariance_from is not None:
        from workbench.linear.uncertainty import covariance_from_fit

        cov = covariance_from_fit(covariance_from, params.names)
        inputs += [covariance_from / "summary.json", covariance_from / "correlation.parquet"]
    check_output(out, inputs, overwrite=overwrite)  # before the model is built
    config = {"at": at, "sweep": sweep, "params_file": str(params_file) if params_file else None,
              "covariance_from": str(covariance_from) if covariance_from else None}
    summary = linearize_to_folder(default_model(), params, op, out, sweep=spec, config=config, inputs=inputs,
                                  overwrite=overwrite, progress=info, covariance=cov)
    headline = {k: summary[k] for k in HEADLINE if k in summary}
    headline.update(out=str(out), sweep_points=len(summary.get("sweep", [])))
    emit(headline if not as_json else {**summary, "out": str(out)}, as_json, _render)


HEADLINE = ("Kq", "Kc", "Kp", "Kp_system", "omega_h", "omega_mode", "zeta_h", "gain_margin_db", "phase_margin_deg",
            "gain_crossover_hz", "phase_crossover_hz", "bandwidth_hz", "leak_feature", "spool_gain",
            "spool_bandwidth_hz", "min_dynamic_stiffness", "dKp_system_dleak")


def _render(summary: dict[str, Any]) -> None:
    from rich.table import Table

    from workbench.linear.folder import UNITS

    table = Table(title=f"linearize -> {summary['out']}", show_header=False)
    for key, value in summary.items():
        if key == "out":
            continue
        shown = f"{value:.6g}" if isinstance(value, float) else str(value)
        table.add_row(key, f"{shown} {UNITS.get(key, '')}".rstrip())
    stdout.print(table)
