"""`workbench export-fmu`: the (calibrated) EHSA as an FMI 3.0 model-exchange FMU plus a result folder beside it.

A thin layer over `workbench.fmu.folder.export_fmu_to_folder`; the parameter file, the output paths, the C
compiler and FMPy are checked before anything is built or written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from workbench.cli.common import JSON_OPTION, OverwriteOption, emit, info, stdout


def register(app: typer.Typer) -> None:
    app.command("export-fmu")(export_fmu_command)


def export_fmu_command(
    out: Annotated[Path, typer.Option("--out", metavar="FILE.fmu", help="The .fmu file to write; the result "
                                      "folder <stem>-fmu/ goes beside it.")],
    params_file: Annotated[Path | None, typer.Option("--params-file", help="Calibrated parameters, TOML.")] = None,
    standby: Annotated[bool, typer.Option("--standby/--single", help="Both units (A and the stand-by twin B) "
                                          "or EHSA A alone.")] = False,
    check: Annotated[bool, typer.Option("--check/--no-check", help="Check the FMU under FMPy.")] = True,
    overwrite: OverwriteOption = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Export the EHSA as an FMU (inputs, bench channels as outputs, every parameter tunable) and check it."""
    from workbench.fmu.folder import export_fmu_to_folder
    from workbench.model.parameters import ParameterSet

    params = ParameterSet.from_toml(params_file) if params_file is not None else ParameterSet.nominal()
    config = {"params_file": str(params_file) if params_file else None, "standby": standby, "check": check}
    summary = export_fmu_to_folder(params, out, params_file=params_file, standby=standby, overwrite=overwrite,
                                   check=check, config=config, progress=info)
    emit(summary, as_json, _render)


def _render(summary) -> None:
    verdict = {True: "PASS", False: "FAIL", None: "not checked"}[summary["passed"]]
    stdout.print(f"{summary['fmu']['path']}  sha256 {summary['fmu_sha256'][:16]}...  checks: {verdict}")
