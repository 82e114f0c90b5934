"""Reading a parameter table (`workbench.model.ParameterSet` or the toy's table) as plain arrays.

The only module that knows the attribute names of a parameter table, so the estimator works on any table that
has names, values, nominal values, production sigmas, bounds and units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TableArrays:
    names: tuple[str, ...]
    values: np.ndarray
    nominal: np.ndarray
    sigma: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    units: tuple[str, ...]


def _first(obj, *names, default=None):
    for n in names:
        if hasattr(obj, n):
            v = getattr(obj, n)
            return v() if callable(v) and not isinstance(v, np.ndarray) else v
    return default


def _as_array(v, names: tuple[str, ...], fill: float) -> np.ndarray:
    if v is None:
        return np.full(len(names), fill)
    if isinstance(v, dict):
        return np.array([float(v.get(n, fill)) for n in names])
    return np.asarray(v, dtype=float).ravel()


def table_arrays(table) -> TableArrays:
    """Names, current values, nominal values, sigmas, bounds and units of a parameter table (SI)."""
    records = getattr(table, "parameters", None)
    if records and hasattr(records[0], "sigma"):
        # workbench.model.ParameterSet: a tuple of Parameter records; its nominal is the table's own nominal
        nominal = table.nominal() if hasattr(type(table), "nominal") else table
        nom = {par.name: par.value for par in nominal.parameters}
        return TableArrays(
            names=tuple(par.name for par in records),
            values=np.array([par.value for par in records], dtype=float),
            nominal=np.array([nom.get(par.name, par.value) for par in records], dtype=float),
            sigma=np.array([par.sigma for par in records], dtype=float),
            lower=np.array([par.lower for par in records], dtype=float),
            upper=np.array([par.upper for par in records], dtype=float),
            units=tuple(par.unit for par in records),
        )
    names = tuple(_first(table, "names", "param_names"))
    values = _as_array(_first(table, "values"), names, np.nan)
    nominal = _as_array(_first(table, "nominal_values", "nominal_array", default=values), names, np.nan)
    sigma = _as_array(_first(table, "sigma", "sigmas"), names, 0.0)
    lower = _as_array(_first(table, "lower", "lower_bounds"), names, -np.inf)
    upper = _as_array(_first(table, "upper", "upper_bounds"), names, np.inf)
    units = _first(table, "units", default=None)
    if isinstance(units, dict):
        units = tuple(str(units.get(n, "")) for n in names)
    units = tuple(units) if units is not None else ("",) * len(names)
    return TableArrays(names, values, nominal, sigma, lower, upper, units)


def with_values(table, values: dict[str, float]):
    """A copy of `table` with some values replaced (the table's own `replace`)."""
    return table.replace(**values)


def with_array(table, values: np.ndarray):
    """A copy of `table` whose values are the full SI vector `values` (in the table's name order)."""
    if hasattr(table, "with_values"):
        return table.with_values(values)
    arr = table_arrays(table)
    changed = {n: float(v) for n, v, old in zip(arr.names, values, arr.values, strict=True) if v != old}
    return table.replace(**changed) if changed else table
