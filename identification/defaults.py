"""Defaults of the calibration that are not hyper-parameter values: the estimated set a model documents and the
sensor gain errors of the reference bench.

The EHSA model's default set is `workbench.model.parameters.DEFAULT_ESTIMATED` (its `default_estimated`),
chosen in docs/IDENTIFIABILITY.md.
"""

from __future__ import annotations

from bench_data.errors import BadInputError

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
    """The model's documented default estimated set (`model.default_estimated`); `BadInputError` naming
    `params` when it documents none."""
    if not model.default_estimated:
        raise BadInputError("params", "this model has no default parameter set; name the parameters to fit")
    return tuple(model.default_estimated)
