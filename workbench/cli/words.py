"""Command-line words to Python objects: NAME=VALUE options to a parameter set (shared by the commands).

Values carry their units ("345 bar", "2 L/min", "0.3 mm", "10s"); a bare number is SI. Unknown names and bad
values raise `BadInputError` naming the flag and the key: this is the one place where library arguments become
flags.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable
from pathlib import Path

from bench_data.errors import BadInputError
from bench_data.units import parse_quantity


def _split(item: str, flag: str) -> tuple[str, str]:
    name, sep, value = item.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise BadInputError(flag, f"expected NAME=VALUE, got {item!r}")
    return name.strip(), value.strip()


def is_leakage_parameter(name: str) -> bool:
    """Whether a parameter is a seal gap that may also be given as a leakage flow (`h_leak`, `B_h_leak`)."""
    return name == "h_leak" or name.endswith("_h_leak")


def parameters_from_cli(
    params: Iterable[str] = (), faults: Iterable[str] = (), params_file: str | Path | None = None, base=None,
    *, temperature: float | None = None, echo: Callable[[str], None] | None = None,
):
    """A ParameterSet: `base` (nominal) <- `params_file` (TOML) <- `--param NAME=VALUE` <- `--fault NAME=SEV`.

    A leakage (`--fault leakage=...`, `--param h_leak=...`) is a seal gap or a flow at a reference pressure
    (`workbench.model.leakage.parse_leakage`, at the oil `temperature` in K); `echo` receives its one line,
    and one line for each other value typed in another unit than the parameter's engineering one
    ("--param stroke_half: 1.4 in = 35.56 mm").
    """
    from bench_data.units import convert, typed_unit
    from workbench.model.leakage import parse_leakage
    from workbench.model.parameters import ParameterSet, fault_parameter

    def value_of(target: str, text: str, where: str, pset) -> float:
        if not is_leakage_parameter(target):
            spec = pset.spec(target)
            value = parse_quantity(text, spec.unit, where)
            typed = typed_unit(text)
            if echo is not None and typed and spec.eng_unit and _differs(value, spec.unit, typed, spec.eng_unit):
                # a value typed in another unit than the table's engineering one: echoed in both (one rule)
                echo(f"{where}: {convert(value, spec.unit, typed):.6g} {typed} = "
                     f"{convert(value, spec.unit, spec.eng_unit):.6g} {spec.eng_unit}")
            return value
        level = parse_leakage(text, pset, temperature=temperature, where=where)
        if echo is not None:
            echo(f"{where}: {level.describe()}")
        return level.gap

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
        updates[name] = value_of(name, text, f"--param {name}", pset)
    for item in faults:
        name, text = _split(item, "--fault")
        try:
            target = fault_parameter(name, pset)
        except BadInputError as err:
            raise BadInputError(f"--fault {name}", err.what) from None
        if target in given:
            raise BadInputError(f"--fault {name}", f"sets {target}, already given ({given[target]!r})")
        given[target] = item
        updates[target] = value_of(target, text, f"--fault {name}", pset)
    try:
        return pset.replace(updates)
    except BadInputError as err:
        raise BadInputError(f"--param {err.where}", err.what) from None


def _differs(value: float, si_unit: str, typed: str, eng_unit: str) -> bool:
    """Whether `typed` is another unit than `eng_unit` for this value (not merely another spelling)."""
    from bench_data.units import convert

    try:
        a, b = convert(1.0, typed, si_unit), convert(1.0, eng_unit, si_unit)
    except Exception:  # noqa: BLE001 - pint's errors: not comparable, say it
        return True
    return abs(a - b) > 1e-12 * abs(b)


def set_by_cli(params: Iterable[str], faults: Iterable[str], pset) -> set[str]:
    """The parameter names that `--param NAME=VALUE` and `--fault NAME=LEVEL` items set (names as given are
    checked by `parameters_from_cli`)."""
    from workbench.model.parameters import fault_parameter

    names = {_split(item, "--param")[0] for item in params}
    for item in faults:
        with contextlib.suppress(BadInputError):
            names.add(fault_parameter(_split(item, "--fault")[0], pset))
    return names


def leakage_in_at(at: str, params, fault_names: tuple[str, ...] = ()):
    """`--at` of linearize with its leakage in the one vocabulary: (OperatingPoint, LeakageLevel or None).

    The `leak=` item may be a seal gap or a flow at a stated or the default reference pressure
    (`workbench.model.leakage.parse_leakage`); it is converted at the point's oil temperature with `params` and
    handed to the trim as the seal gap.
    """
    from workbench.linear.spec import parse_at
    from workbench.model.leakage import parse_leakage

    items = [item for item in (s.strip() for s in at.split(",")) if item]
    leak = [item for item in items if item.partition("=")[0].strip().lower() == "leak"]
    if len(leak) > 1:
        raise BadInputError("leak", "given twice")
    op = parse_at(", ".join(item for item in items if item not in leak), fault_names)
    if not leak:
        return op, None
    level = parse_leakage(leak[0].partition("=")[2], params, temperature=op.oil_temperature, where="leak")
    from workbench.linear.trim import MIN_GAP

    return op.replace(seal_gap=max(level.gap, MIN_GAP), leak_flow=None), level
