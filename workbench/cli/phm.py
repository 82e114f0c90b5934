"""`workbench phm ...`: the PHM command group (fleet, diagnose, prognose).

A minimal group for the prognosis branch; each command module adds itself through its `register_phm(phm_app)`.
"""

from __future__ import annotations

import typer

from workbench.cli.phm_prognose import register_phm as register_prognose

phm_app = typer.Typer(help="Prognostics and health management: fleet, diagnosis, prognosis.", no_args_is_help=True)
register_prognose(phm_app)


def register(app: typer.Typer) -> None:
    app.add_typer(phm_app, name="phm")
