"""`workbench phm diagnose FLEET_DIR --out DIR`: baseline detection (Eq. 8) and the QP linear SVM over a fleet.

A thin layer over `phm.diagnosis.diagnose_to_folder`: the fleet folder and the configuration are read and
checked, and everything is computed, before the result folder is written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from workbench.cli.common import JSON_OPTION, OverwriteOption, emit, info, stdout

HEADLINE = ("false_alarms", "healthy_flights", "missed_detections", "mean_leakage_at_detection_lpm_270bar",
            "classification_rate_onset", "classification_rate_mild", "solver", "solver_status")


def register_phm(phm_app: typer.Typer) -> None:
    phm_app.command("diagnose")(diagnose_command)


def diagnose_command(
    fleet_dir: Annotated[Path, typer.Argument(help="A phm-fleet folder (features.parquet, truth.parquet).")],
    out: Annotated[Path, typer.Option("--out", help="Result folder to write (kind phm-diagnosis).")],
    config: Annotated[Path | None, typer.Option("--config", help="Diagnosis settings, TOML ([diagnose] "
                                                "table; see phm/diagnose_config.py).")] = None,
    overwrite: OverwriteOption = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Detect faults against each actuator's healthy baseline, name them with the QP linear SVM, score them."""
    from phm.diagnosis import diagnose_to_folder

    summary = diagnose_to_folder(fleet_dir, out, config, progress=info, overwrite=overwrite)
    headline = {k: summary.get(k) for k in HEADLINE}
    headline["out"] = str(out)
    emit(headline if not as_json else {**summary, "out": str(out)}, as_json, _render)


def _render(headline: dict[str, Any]) -> None:
    from rich.table import Table

    table = Table(title=f"phm diagnose -> {headline['out']}", show_header=False)
    for key, value in headline.items():
        if key != "out":
            table.add_row(key, f"{value:.4g}" if isinstance(value, float) else str(value))
    stdout.print(table)
