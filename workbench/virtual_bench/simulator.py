"""The unit under test as the bench sees it: the EHSA model (`workbench.model`) with the unit's parameters,
simulated by `workbench.simulation.simulate` on the bench's fine grid.

Only the virtual bench, inside `bench_data`, uses `workbench` (DESIGN.md); imports are lazy, inside functions.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from bench_data.errors import BadInputError

#: Names in the parameter table of the geometry the bench needs (stall load, slow-ramp amplitude).
HALF_STROKE = "stroke_half"
AREA_EXTEND = "piston_area_extend"
AREA_RETRACT = "piston_area_retract"


def bench_model():
    """The EHSA model in its bench configuration: EHSA A alone on the bench's equivalent mass, external force
    (seed, section 3.2: one actuator in position control on an equivalent translating mass)."""
    from workbench.model import ModelConfig, build_model

    return build_model(ModelConfig(standby=False, load="bench"))


class EHSASimulator:
    """`UnitSimulator` over the EHSA model: geometry from the parameters, outputs on the caller's grid."""

    def __init__(self, params: Any, method: str | None = None, model: Any = None, rtol: float = 1e-6):
        self.params = params
        self.model = bench_model() if model is None else model
        self.method = method or "cvodes"
        self.rtol = rtol
        self.half_stroke = float(params[HALF_STROKE])
        self.piston_area_1 = float(params[AREA_EXTEND])
        self.piston_area_2 = float(params[AREA_RETRACT])

    def simulate(self, time: np.ndarray, inputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Outputs (SI) on the uniform grid `time`; the inputs are piecewise linear between its points."""
        from workbench.simulation.inputs import InputSignals
        from workbench.simulation.simulate import simulate

        known = set(self.model.input_names)
        missing = sorted(set(inputs) - known)
        if missing:
            raise BadInputError(f"input {missing[0]}", "the EHSA model has no such input (the bench needs it)")
        signals = InputSignals(time, dict(inputs))
        result = simulate(self.model, self.params, signals, method=self.method, rtol=self.rtol, grid=time)
        return {name: np.asarray(values) for name, values in result.outputs.items()}
