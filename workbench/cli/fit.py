"""`workbench fit`: grey-box calibration of the EHSA model against bench runs, into a result folder.

A few lines over `identification.fit_to_folder`: the runs are read, the `Calibrator` is built from the config file
and the flags, and every bad input is reported before anything is computed or written (library arguments named
by their flags: `workbench.cli.common.flag_for`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from workbench.cli.common import JSON_OPTION, OverwriteOption, emit, info, stdout


def register(app: typer.Typer) -> None:
    app.command("fit")(fit_command)


def fit_command(
    runs: Annotated[list[Path], typer.Argument(help="Bench run files, or folders of them (a campaign).")],
    out: Annotated[Path, typer.Option("--out", help="Result folder to write.")],
    params: Annotated[str | None, typer.Option("--params", help="Parameters to estimate, NAME,NAME,... "
                                               "(default: the ten of model.parameters.DEFAULT_ESTIMATED, "
                                               "chosen in docs/IDENTIFIABILITY.md).")] = None,
    holdout: Annotated[str | None, typer.Option("--holdout", help="Runs kept out of the fit and used for "
                                                "validation, RUN,RUN,... (test ids or file stems).")] = None,
    config: Annotated[Path | None, typer.Option("--config", help="fit.toml with fit settings "
                                                "(see identification.config).")] = None,
    params_file: Annotated[Path | None, typer.Option("--start", "--params-file", help="Parameter TOML to start "
                                                     "from: the estimated parameters start at its values, the "
                                                     "others are held at them; the prior stays the production "
                                                     "tolerance around nominal (default: the nominal table).")
                           ] = None,
    undetermined: Annotated[str | None, typer.Option("--undetermined-value", help="Value in calibrated.toml of "
                                                     "a parameter the runs did not determine: nominal "
                                                     "(default) or estimate.")] = None,
    overwrite: OverwriteOption = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Calibrate the unit's parameters on bench runs; write estimates with 95 % intervals, validation on the
    held-out runs, plots, the solver log and calibrated.toml (usable with --params-file everywhere)."""
    from bench_data.results import check_output
    from identification import Calibrator, fit_to_folder, load_fit_config, read_runs, run_files
    from workbench.model import ParameterSet

    kwargs = load_fit_config(config)
    if params:
        kwargs["params"] = [p.strip() for p in params.split(",") if p.strip()]
    if undetermined is not None:
        kwargs["undetermined_value"] = undetermined
    if holdout:
        kwargs["holdout"] = [h.strip() for h in holdout.split(",") if h.strip()]
    files = run_files(runs)
    inputs = files + [p for p in (params_file, config) if p is not None]
    check_output(out, inputs, overwrite=overwrite)
    cal = Calibrator(table=ParameterSet.from_toml(params_file) if params_file else None, **kwargs)
    data = read_runs(files)
    cal.check(data)  # every bad input is reported before anything is computed
    summary = fit_to_folder(data, cal, out, inputs=inputs, overwrite=overwrite, progress=info)
    emit(summary, as_json, _render)


def _render(summary: dict) -> None:
    stdout.print(f"fit of {summary['unit'].get('serial_number') or 'unit'}: {summary['solver']['status']}")
    for p in summary["parameters"]:
        lo, hi = (f"{v:.6g}" if v is not None else "inf" for v in (p["ci95_low"], p["ci95_high"]))
        used = "" if p["used_value"] == p["estimate"] else f"; calibrated.toml keeps nominal {p['used_value']:.6g}"
        ratio = "inf" if p["std_ratio"] is None else f"{p['std_ratio']:.2f}"
        stdout.print(f"  {p['name']:32s} {p['estimate']:.6g} {p['unit']}  [{lo}, {hi}]  posterior std "
                     f"{ratio} prior std: {p['determination']}{used}")
    for v in summary["validation"]:
        fits = ", ".join(f"{c} {f:.1f} %" for c, f in v["fit"].items())
        stdout.print(f"  validation {v['run']}: {fits}")
