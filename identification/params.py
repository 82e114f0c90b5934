"""What the identification needs of a parameter table and of a model, as `typing.Protocol`s, and the table read
as plain arrays.

`workbench.model.ParameterSet` and `workbench.model.EHSAModel` satisfy them; so does any other table or model
that offers the same members (the tests' small stiff toy, `tests/toy_model.py`). Nothing here guesses attribute
names: a table or model without one of these members fails where the member is used.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class ParameterRecord(Protocol):
    """One row of a parameter table (SI)."""

    name: str
    value: float
    unit: str
    sigma: float  # production tolerance (1 sigma); 0: not toleranced, cannot be estimated
    lower: float
    upper: float


@runtime_checkable
class ParameterTable(Protocol):
    """An immutable table of parameters in the order of the model's `p` vector."""

    @property
    def parameters(self) -> Sequence[ParameterRecord]: ...

    def nominal(self) -> ParameterTable:
        """The nominal table of the same structure: its values are the centres of the tolerances."""
        ...

    def with_values(self, values: Iterable[float]) -> ParameterTable:
        """A copy with the whole value vector (SI, table order) replaced."""
        ...


@runtime_checkable
class CalibratableModel(Protocol):
    """A semi-explicit DAE (`workbench.model.dae.SymbolicDAE` fields) with what the calibration needs besides.

    Members beyond the DAE: `param_names` (the order of `p`), `default_estimated` (the documented default set
    of estimated parameters), `integrator_state_scale` (typical magnitude of each state as the integrators see
    it, for one absolute tolerance over all states), `inputs()` (the input vector with the model's defaults: the
    values of the inputs the bench does not record) and `initial_state(table, u0) -> (x0, z0)` (a consistent
    steady state for constant inputs `u0`).
    """

    x: Any
    z: Any
    u: Any
    p: Any
    ode: Any
    alg: Any
    y: Any
    state_names: tuple[str, ...]
    alg_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    param_names: tuple[str, ...]
    default_estimated: tuple[str, ...]

    @property
    def integrator_state_scale(self) -> Mapping[str, float]: ...

    def inputs(self) -> np.ndarray: ...

    def initial_state(self, params: Any, u0: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class TableArrays:
    names: tuple[str, ...]
    values: np.ndarray
    nominal: np.ndarray
    sigma: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    units: tuple[str, ...]


def table_arrays(table: ParameterTable) -> TableArrays:
    """Names, current values, nominal values, sigmas, bounds and units of a parameter table (SI)."""
    records = table.parameters
    nom = {par.name: par.value for par in table.nominal().parameters}
    return TableArrays(
        names=tuple(par.name for par in records),
        values=np.array([par.value for par in records], dtype=float),
        nominal=np.array([nom.get(par.name, par.value) for par in records], dtype=float),
        sigma=np.array([par.sigma for par in records], dtype=float),
        lower=np.array([par.lower for par in records], dtype=float),
        upper=np.array([par.upper for par in records], dtype=float),
        units=tuple(par.unit for par in records),
    )


def with_array(table: ParameterTable, values: np.ndarray) -> ParameterTable:
    """A copy of `table` whose values are the full SI vector `values` (in the table's order)."""
    return table.with_values(values)
