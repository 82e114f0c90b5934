"""`workbench phm prognose`: the fleet prognosis (SIR filter, RLS-tuned model, RUL, risk, Saxena metrics).

A thin layer over `phm.prognose.prognose_to_folder`; every input is checked before anything is computed or written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from workbench.cli.common import JSON_OPTION, OverwriteOption, emit, info, stdout


def register_phm(phm_app: typer.Typer) -> None:
    """Add the `prognose` command to the `phm` command group."""
    phm_app.command("prognose")(prognose_command)


def prognose_command(
    diagnosis_dir: Annotated[Path, typer.Argument(help="A phm-diagnosis result folder.")],
    out: Annotated[Path, typer.Option("--out", help="Result folder to write (kind phm-prognosis).")],
    alpha: Annotated[float, typer.Option("--alpha", help="Saxena alpha: accuracy band (PH: +-alpha t_EoL; "
                                         "alpha-lambda: +-alpha of the true RUL).")] = 0.2,
    beta: Annotated[float, typer.Option("--beta", help="Least probability mass inside the band.")] = 0.5,
    lam: Annotated[float, typer.Option("--lam", help="Where RA and alpha-lambda are scored: fraction of the way "
                                       "from the first prediction to the end of life.")] = 0.5,
    particles: Annotated[int, typer.Option("--particles", help="Particles of the filter.")] = 5000,
    trajectories: Annotated[int, typer.Option("--trajectories", help="Paths of each RUL prediction.")] = 1000,
    forgetting: Annotated[float, typer.Option("--forgetting", help="RLS forgetting factor.")] = 0.99,
    growth: Annotated[str, typer.Option("--growth", help="State model: constant, time (rate linear in time) or "
                                        "state (rate linear in the leakage).")] = "time",
    resampling: Annotated[str, typer.Option("--resampling", help="systematic, stratified, residual or "
                                            "multinomial.")] = "systematic",
    feature: Annotated[str, typer.Option("--feature", help="The leakage feature column.")] = "f_HALeak",
    seed: Annotated[int, typer.Option("--seed", help="Seed of every random draw.")] = 0,
    temperature: Annotated[bool, typer.Option("--temperature/--no-temperature",
                                              help="Give the measurement model the fleet's oil temperature "
                                                   "(a term linear in it), when the fleet records it.")] = True,
    overwrite: OverwriteOption = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Track the leakage of every detected actuator, predict its RUL and risk of failure, score the predictions."""
    from phm.prognose import PrognoseSettings, prognose_to_folder

    settings = PrognoseSettings(alpha=alpha, beta=beta, lam=lam, n_particles=particles,
                                n_trajectories=trajectories, forgetting=forgetting, growth=growth,
                                resampling=resampling, feature=feature, seed=seed, temperature=temperature)
    summary = prognose_to_folder(diagnosis_dir, out, settings, overwrite=overwrite, progress=info)
    emit({**summary, "out": str(out)}, as_json, _render)


def _render(summary: dict[str, Any]) -> None:
    from rich.table import Table

    def pct(v: float | None) -> str:
        return "n/a" if v is None else f"{100 * v:.1f} %"

    table = Table(title=f"phm prognose -> {summary['out']} (alpha {summary['alpha']:g}, beta {summary['beta']:g}, "
                        f"lambda {summary['lam']:g})")
    for col in ("actuator", "t_detect (FH)", "t_EoL (FH)", "RA", "CRA", "PH (FH)", "alpha-lambda"):
        table.add_column(col)
    for a in summary["actuators"]:
        table.add_row(str(a["actuator"]), _num(a["t_detect_fh"]), _num(a["t_eol_fh"]), pct(a["RA"]), pct(a["CRA"]),
                      _num(a["PH_FH"]), "-" if a["alpha_lambda"] is None else ("pass" if a["alpha_lambda"] else
                                                                                "fail"))
    table.add_row("fleet", "", "", pct(summary["mean_RA"]), pct(summary["mean_CRA"]), _num(summary["mean_PH_FH"]),
                  pct(summary["alpha_lambda_pass_rate"]))
    stdout.print(table)


def _num(v: float | None) -> str:
    return "-" if v is None else f"{v:.1f}"
