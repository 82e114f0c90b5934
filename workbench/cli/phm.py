"""`workbench phm ...`: the prognostics commands as one typer group.

Each PHM command lives in its own module of this package and registers itself on the group through
`register_phm(phm_app)`; add a module to `PHM_MODULES` to add its command (`phm_fleet` for `phm fleet`,
`phm_prognose` for `phm prognose`).
"""

from __future__ import annotations

import importlib

import typer

#: Modules of this package that register `phm` sub-commands, in the order they appear in `phm --help`.
PHM_MODULES: list[str] = ["phm_fleet", "phm_diagnose", "phm_prognose"]

phm_app = typer.Typer(
    help="Prognostics and health management: fleet database, diagnosis (detection and classification), "
         "prognosis.",
    no_args_is_help=True,
)


def register(app: typer.Typer) -> None:
    for name in PHM_MODULES:
        importlib.import_module(f"workbench.cli.{name}").register_phm(phm_app)
    app.add_typer(phm_app, name="phm")
