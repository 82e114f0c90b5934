"""From command-line words to a model, a parameter set and a scenario (shared by `workbench simulate` and scripts).

Values carry their units ("345 bar", "2 L/min", "0.3 mm", "10s"); a bare number is SI. Unknown names and bad
values raise `BadInputError` naming the flag and the key.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from pathlib import Path

from bench_data.errors import BadInputError
from bench_data.units import parse_quantity


def parse_value(text: str, si_unit: str, where: str) -> float:
    """'345 bar' / '0.3mm' / '10s' / '2e-3' -> float in `si_unit` (a bare number is already SI)."""
    return parse_quantity(text, si_unit, where)


@functools.cache
def default_model():
    """The full two-actuator EHSA model with the default configuration (built once per process)."""
    from workbench.model.ehsa import ModelConfig, build_model

    return build_model(ModelConfig())


def _split(item: str, flag: str) -> tuple[str, str]:
    name, sep, value = item.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise BadInputError(flag, f"expected NAME=VALUE, got {item!r}")
    return name.strip(), value.strip()


def fault_parameter(name: str, base) -> str:
    """The parameter behind a fault name: 'magnet', 'fault_magnet', 'leakage'/'h_leak' (seal gap of EHSA A)."""
    from workbench.model.parameters import FAULT_NAMES

    aliases = {"leakage": "h_leak", "internal_leakage": "h_leak", "h_leak": "h_leak"}
    for candidate in (aliases.get(name), name, f"fault_{name}"):
        if candidate and (candidate in FAULT_NAMES or candidate == "h_leak") and candidate in base:
            return candidate
    known = ", ".join(sorted({n.removeprefix("fault_") for n in FAULT_NAMES} | {"leakage"}))
    raise BadInputError(f"--fault {name}", f"unknown fault (known: {known})")


def parameters_from_cli(
    params: Iterable[str] = (), faults: Iterable[str] = (), params_file: str | Path | None = None, base=None,
):
    """A ParameterSet: `base` (nominal) <- `params_file` (TOML) <- `--param NAME=VALUE` <- `--fault NAME=SEV`."""
    from workbench.model.parameters import ParameterSet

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
        updates[name] = parse_value(text, pset.spec(name).unit, f"--param {name}")
    for item in faults:
        name, text = _split(item, "--fault")
        target = fault_parameter(name, pset)
        if target in given:
            raise BadInputError(f"--fault {name}", f"sets {target}, already given ({given[target]!r})")
        given[target] = item
        updates[target] = parse_value(text, pset.spec(target).unit, f"--fault {name}")
    try:
        return pset.replace(updates)
    except BadInputError as err:
        raise BadInputError(f"--param {err.where}", err.what) from None


def half_stroke(params, default: float = 0.025) -> float:
    """Half stroke (m) of the actuator, to size the built-in scenarios; `default` if the table has none."""
    for name in ("stroke_half", "half_stroke"):
        if name in params:
            return float(params[name])
    return default
