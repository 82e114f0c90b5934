"""The EHSA physics model (seed section 3.1) as one symbolic CasADi DAE, its parameter table and fault modes.

    from workbench.model import build_model, ModelConfig, ParameterSet
    model = build_model(ModelConfig(standby=True, load="bench"))
    params = ParameterSet.nominal().replace(fault_magnet=0.2)
    x0, z0 = model.initial_state(params, model.inputs(load_force=45e3))

Components: `fluid`, `servovalve`, `actuator`, `leakage`, `modevalve`, `controller`, `aero`; assembly in `ehsa`.
"""

from workbench.model.ehsa import INPUT_NAMES, EHSAModel, ModelConfig, build_model, default_model
from workbench.model.parameters import FAULT_NAMES, Parameter, ParameterSet

__all__ = ["EHSAModel", "FAULT_NAMES", "INPUT_NAMES", "ModelConfig", "Parameter", "ParameterSet", "build_model",
           "default_model"]
