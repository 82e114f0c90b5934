"""Command-line words to Python objects: NAME=VALUE options to a parameter set (shared by the commands).

Values carry their units ("345 bar", "2 L/min", "0.3 mm", "10s"); a bare number is SI. Unknown names and bad
values raise `BadInputError` naming the flag and the key: this is the one place where library arguments become
flags.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from bench_data.errors import BadInputError
from bench_data.units import parse_quantity


def _split(item: str, flag: str) -> tuple[str, str]:
    name, sep, value = item.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise BadInputError(flag, f"expected NAME=VALUE, got {item!r}")
    return name.strip(), value.strip()


def parameters_from_cli(
    params: Iterable[str] = (), faults: Iterable[str] = (), params_file: str | Path | None = None, base=None,
):
    """A ParameterSet: `base` (nominal) <- `params_file` (TOML) <- `--param NAME=VALUE` <- `--fault NAME=SEV`."""
    from workbench.model.parameters import ParameterSet, fault_parameter

    pset = base if base is not None else ParameterSet.nominal()
    if params_file is not None:
        pset = ParameterSet.from_toml(params_file, base=pset)
    updates: dict[str, float] = {}
    given: dict[str, str] = {}  # parameter -> the item that set it: a second value is refused, not overridden
    for item in params:
        name, text = _split(item, "--param")
        if name not in pset:
            raise BadInputError(f"--param {name}", "unknown parameter")
        if name in given:
            raise BadInputError(f"--param {name}", f"given twice ({given[name]!r} and {item!r})")
        given[name] = item
        updates[name] = parse_quantity(text, pset.spec(name).unit, f"--param {name}")
    for item in faults:
        name, text = _split(item, "--fault")
        try:
            target = fault_parameter(name, pset)
        except BadInputError as err:
            raise BadInputError(f"--fault {name}", err.what) from None
        if target in given:
            raise BadInputError(f"--fault {name}", f"sets {target}, already given ({given[target]!r})")
        given[target] = item
        updates[target] = parse_quantity(text, pset.spec(target).unit, f"--fault {name}")
    try:
        return pset.replace(updates)
    except BadInputError as err:
        raise BadInputError(f"--param {err.where}", err.what) from None
