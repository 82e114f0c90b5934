"""Where the linear analysis finds the physical pieces of a model: states, inputs, outputs and parameters by role.

The analysis is generic over any CasADi DAE with the `EHSAModel` contract (`x, z, u, p, ode, alg, y` and their
name tuples). What it needs to know about the physics (which state is the spool position, which output is the
metering flow into chamber 1, which parameter is piston area 1) is looked up here by role, each role with the
names it accepts in order of preference, so a renamed variable in the model is a one-line change in this file.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from bench_data.errors import ComputationError

#: role -> accepted state names
STATE_ROLES: dict[str, tuple[str, ...]] = {
    "rod_position": ("x_rod", "rod_position"),
    "rod_velocity": ("v_rod", "rod_velocity"),
    "spool_position": ("x_spool", "spool_position"),
    "spool_velocity": ("v_spool", "spool_velocity"),
    "p1": ("p1",),
    "p2": ("p2",),
    "coil_current_1": ("i1", "coil_current_1"),
    "coil_current_2": ("i2", "coil_current_2"),
    "controller_integral": ("i_integral", "controller_integral"),
    "seal_gap": ("seal_gap",),  # a gap state set from the operating point (EHSAModel: h_leak is a parameter)
}

#: role -> accepted input names
INPUT_ROLES: dict[str, tuple[str, ...]] = {
    "position_command": ("position_command",),
    "supply_pressure": ("supply_pressure",),
    "return_pressure": ("return_pressure",),
    "load_force": ("load_force",),
    "oil_temperature": ("oil_temperature",),
    "restrictor_area": ("restrictor_area",),
}

#: role -> accepted output names
OUTPUT_ROLES: dict[str, tuple[str, ...]] = {
    "rod_position": ("rod_position",),  # as measured (LVDT): what the loop closes on
    "rod_position_true": ("rod_position_true", "rod_position"),  # where the rod is: what the trim imposes
    "piston_force": ("piston_force",),
    "rod_velocity": ("rod_velocity",),
    "spool_position": ("spool_position",),
    "delta_p": ("delta_p",),
    "p1": ("p1",),
    "p2": ("p2",),
    "metering_flow_1": ("q1", "metering_flow_1"),  # into chamber 1
    "metering_flow_2": ("q2", "metering_flow_2"),  # into chamber 2
    "leak_flow": ("leak_flow", "q_leak"),
}

#: role -> accepted parameter names
PARAM_ROLES: dict[str, tuple[str, ...]] = {
    "piston_area_1": ("piston_area_extend", "A1"),
    "piston_area_2": ("piston_area_retract", "A2"),
    "seal_gap": ("h_leak",),
    "deadband": ("controller_deadband", "deadband"),
}

#: role -> every parameter that plays it (all present ones are used)
PARAM_GROUPS: dict[str, tuple[str, ...]] = {
    "coulomb_friction": ("seal_coulomb_friction", "seal_friction_pressure_coeff", "spool_coulomb_friction"),
    "deadband": ("controller_deadband", "deadband"),
    "moving_mass": ("rod_mass", "bench_mass", "m"),  # masses the rod drives on the bench (rigid links)
}


def find(names: Sequence[str], role: str, table: dict[str, tuple[str, ...]], *, required: bool = True) -> int:
    """Index in `names` of the variable that plays `role` (-1 if absent and not required)."""
    for candidate in table.get(role, (role,)):
        if candidate in names:
            return list(names).index(candidate)
    if role in names:
        return list(names).index(role)
    if required:
        raise ComputationError(f"the model has no variable for the role {role!r} (looked for {table.get(role)})")
    return -1


def state(model: Any, role: str, *, required: bool = True) -> int:
    return find(model.state_names, role, STATE_ROLES, required=required)


def input_(model: Any, role: str, *, required: bool = True) -> int:
    return find(model.input_names, role, INPUT_ROLES, required=required)


def output(model: Any, role: str, *, required: bool = True) -> int:
    return find(model.output_names, role, OUTPUT_ROLES, required=required)


def param_name(model: Any, role: str, *, required: bool = True) -> str | None:
    index = find(model.param_names, role, PARAM_ROLES, required=required)
    return None if index < 0 else model.param_names[index]


def param_names(model: Any, role: str) -> list[str]:
    """Every parameter of the model in the group `role` (see PARAM_GROUPS)."""
    return [n for n in PARAM_GROUPS[role] if n in model.param_names]


def param_vector(model: Any, params: Any) -> np.ndarray:
    """Numeric parameter vector in `model.param_names` order from a `ParameterSet`, a mapping or an array."""
    for attr in ("vector", "to_vector", "as_vector"):
        method = getattr(params, attr, None)
        if callable(method):
            try:
                return np.asarray(method(model), dtype=float).ravel()
            except TypeError:
                return np.asarray(method(), dtype=float).ravel()
    values = getattr(params, "values", params)
    if callable(values):
        values = values()
    if isinstance(values, dict) or hasattr(values, "keys"):
        missing = [n for n in model.param_names if n not in values]
        if missing:
            raise ComputationError(f"parameter set lacks {missing[:5]}")
        return np.array([float(_si(values[n])) for n in model.param_names])
    vec = np.asarray(values, dtype=float).ravel()
    if vec.size != len(model.param_names):
        raise ComputationError(f"parameter vector has {vec.size} values, the model {len(model.param_names)}")
    return vec


def _si(value: Any) -> float:
    """A parameter value as a float (a `Parameter` record carries it in `.value` or `.si`)."""
    for attr in ("si", "value"):
        if hasattr(value, attr):
            return float(getattr(value, attr))
    return float(value)
