"""Simulation of the EHSA model: input signals, scenarios, integrators and the `simulate` entry point.

Public API:

- `simulate(model, params, scenario_or_inputs, *, method="ida", rtol, atol, grid, rate, step) ->
  SimulationResult` (`workbench.simulation.simulate`); `check_method(method)`; `METHODS`, the registry's names
- `simulate_to_folder(model, params, scenario, out, ...)`: the same, written as a result folder
  (`workbench.simulation.folder`, the function under `workbench simulate`)
- `SimulationResult` (frozen: time, outputs, states, method, stats; `to_bench_run(metadata)`)
- `InputSignals`, `DEFAULT_INPUTS`, `smooth_step` (`workbench.simulation.inputs`)
- `Scenario`, `Segment`, `builtin_scenario`, `load_scenario_file`, `resolve_scenario`, `BUILTIN_SCENARIOS`
  (`workbench.simulation.scenarios`)
- the integrator runners `run_sundials`, `run_fixed_step`, `run_scipy`, `ScipyRHS` (`...integrators`)
"""

from workbench.simulation.folder import simulate_to_folder
from workbench.simulation.inputs import DEFAULT_INPUTS, InputSignals, smooth_step
from workbench.simulation.scenarios import (
    BUILTIN_SCENARIOS,
    Scenario,
    Segment,
    builtin_scenario,
    half_stroke,
    load_scenario_file,
    resolve_scenario,
)
from workbench.simulation.simulate import METHODS, SimulationResult, check_method, make_grid, simulate

__all__ = [
    "BUILTIN_SCENARIOS", "DEFAULT_INPUTS", "METHODS", "InputSignals", "Scenario", "Segment", "SimulationResult",
    "builtin_scenario", "check_method", "half_stroke", "load_scenario_file", "make_grid", "resolve_scenario",
    "simulate", "simulate_to_folder", "smooth_step",
]
