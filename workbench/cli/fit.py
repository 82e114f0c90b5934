"""`workbench fit`: grey-box calibration of the EHSA model against bench runs, into a result folder.

A few lines over `identification.fit_to_folder`: the runs are read, the `Calibrator` is built from the config file
and the flags, and every bad input is reported before anything is computed or written (library arguments named
by their flags: `workbench.cli.common.flag_for`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from workbench.cli.common import JSON_OPTION, OverwriteOption, ProgressReporter, debug, emit, stdout

#: Threads of a fit unless the config or --threads says otherwise: both cores of the 2-core machines it runs on.
DEFAULT_THREADS = 2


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
    undetermined: Annotated[str | None, typer.Option("--undetermined-value", metavar="nominal|estimate",
                                                     help="Value in calibrated.toml of "
                                                     "a parameter the runs did not determine: nominal "
                                                     "(default) or estimate.")] = None,
    threads: Annotated[int | None, typer.Option("--threads", metavar="N", help="Threads simulating the runs "
                                                "side by side (default: the config's, else 2, both cores of a "
                                                "laptop; CasADi releases the GIL; 1 gives the same "
                                                "result).")] = None,
    overwrite: OverwriteOption = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Calibrate the unit's parameters on bench runs; write estimates with 95 % intervals, validation on the
    held-out runs, plots, the solver log and calibrated.toml (usable with --params-file everywhere).

    The reference campaign (10 parameters, 11 runs) takes about 40 s on one quiet core (benchmarks/RESULTS.md),
    minutes on a shared machine. Progress: one line per solver pass with the cost before and after, an ETA.
    """
    from bench_data.results import check_output
    from identification import Calibrator, fit_to_folder, load_fit_config, read_runs, run_files
    from workbench.model import ParameterSet

    kwargs = load_fit_config(config)
    if threads is not None and threads < 1:
        from bench_data.errors import BadInputError

        raise BadInputError("--threads", f"must be at least 1, got {threads}")
    kwargs["threads"] = threads if threads is not None else kwargs.get("threads", DEFAULT_THREADS)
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
    with ProgressReporter("fit", heartbeat=True) as reporter:
        summary = fit_to_folder(data, cal, out, inputs=inputs, overwrite=overwrite,
                                progress=fit_progress(reporter))
        reporter.update(reporter.done, reporter.done, "every pass done")  # stages without a parameter are skipped
    emit({**summary, "parameters": engineering_parameters(summary["parameters"])}, as_json, _render)


def engineering_parameters(parameters: list[dict]) -> list[dict]:
    """The fit's parameter records with every value in the parameter's engineering unit (`unit`, e.g. um, GPa,
    N/mm) instead of SI; summary.json keeps SI."""
    from bench_data.units import convert
    from workbench.model.parameters import ParameterSet

    table = ParameterSet.nominal()
    out = []
    for p in parameters:
        spec = table.spec(p["name"]) if p["name"] in table else None
        if spec is None or spec.unit == spec.eng_unit:
            out.append(dict(p))
            continue
        record = dict(p, unit=spec.eng_unit, si_unit=p["unit"])
        for key in ("nominal", "estimate", "ci95_low", "ci95_high", "tolerance_low", "tolerance_high", "bound_low",
                    "bound_high", "used_value"):
            if isinstance(p.get(key), int | float):
                record[key] = convert(float(p[key]), spec.unit, spec.eng_unit)
        for key in ("std", "sigma", "prior_std"):  # spreads: the factor of the conversion, no offset
            if isinstance(p.get(key), int | float):
                record[key] = abs(convert(float(p[key]), spec.unit, spec.eng_unit)
                                  - convert(0.0, spec.unit, spec.eng_unit))
        out.append(record)
    return out


def fit_progress(reporter: ProgressReporter) -> Callable[[str], None]:
    """The fit's log lines to the reporter: "fit plan: ... N passes" sets the total, each "pass: ..." line is
    one pass done (shown as "pass 2/7: ..."), estimates in tolerances only with -v, anything else as it is."""
    import re

    def on_line(line: str) -> None:
        plan = re.match(r"fit plan: .*?(\d+) passes", line)
        if plan:
            reporter.update(0, int(plan.group(1)), "starting")
            reporter.message(line)
        elif line.startswith("pass: "):
            done = reporter.done + 1
            text = line.removeprefix("pass: ")
            shown = f"pass {done}/{reporter.total}: {text}" if reporter.total else f"pass {done}: {text}"
            reporter.message(shown)
            reporter.update(done, max(reporter.total or 0, done), text.split(",")[0])
        elif line.startswith("  "):
            debug(line.strip())
        else:
            reporter.message(line)

    return on_line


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
