"""The documented default set of estimated parameters.

A model may name its own (`model.default_estimated`); otherwise the set below, chosen for the EHSA model: the
unit-to-unit parameters that production tolerances make differ between units and that the bench sequence excites
(servo-valve gain and dynamics, metering, oil stiffness, friction and the leak-path gap).
"""

from __future__ import annotations

from bench_data.errors import BadInputError

#: the default set for `workbench.model` (names as in its parameter table)
EHSA_DEFAULT: tuple[str, ...] = ()


#: 1-sigma calibration gain error of the bench's transducers (relative), carried into the intervals of the
#: estimates by the consider covariance for every fitted channel whose gain is not estimated. Values: the sensor
#: classes of the reference bench (LVDTs 0.5 %, pressure transducers and current shunts 0.1 %; stated with their
#: sources in workbench/virtual_bench/acquisition.py:default_sensors); on a real rig, its calibration
#: certificates. A spool-LVDT gain error moves the flow-gain estimate as much as a valve Cd tolerance does.
SENSOR_GAIN_SIGMA: dict[str, float] = {
    "spool_position": 5e-3, "rod_position": 3e-3, "p1": 1e-3, "p2": 1e-3, "delta_p": 1e-3,
    "coil_current_1": 1e-3, "coil_current_2": 1e-3,
}


def default_parameters(model) -> tuple[str, ...]:
    own = getattr(model, "default_estimated", None)
    if own:
        return tuple(own)
    names = set(model.param_names)
    chosen = tuple(n for n in EHSA_DEFAULT if n in names)
    if not chosen:
        raise BadInputError("--params", "this model has no default parameter set; name the parameters to fit")
    return chosen
