"""Linearised pressure-gain analysis of the EHSA model with python-control (issue 6).

Public API:

- `parse_at(text, fault_names) -> OperatingPoint`, `parse_sweep(text, fault_names) -> SweepSpec`
  (`workbench.linear.spec`): operating points in engineering units -> SI.
- `trim.trim(model, params, op) -> TrimPoint` (`workbench.linear.trim`): the steady operating point of the
  nonlinear DAE; `BadInputError` for a load at or beyond stall, `ComputationError` when no equilibrium is found;
  `seal_gap_for_flow`, `leak_flow_at_reference` (leak flow at 270 bar <-> seal gap of any model with a
  seal-gap role; for the EHSA it equals `workbench.model.leakage.gap_for_leak_flow`, tested).
- `linearize.linearize(model, trim_point, inputs=, outputs=, hold=, drive=, minimal=) -> control.StateSpace`
  (`workbench.linear.linearize`): Jacobians with the algebraic variables eliminated, named SI states.
- `transfer.current_to_spool`, `spool_to_delta_p_blocked`, `spool_to_rod_velocity`, `closed_loop`,
  `load_compliance`, `dynamic_stiffness`, `loop_transfer` (`workbench.linear.transfer`).
- `valve_coefficients(model, tp) -> ValveCoefficients(Kq, Kc, Kp, ...)`, `hydraulic_mode(model, tp) ->
  HydraulicMode(omega_h, zeta_h, stiffness, mass, omega_mode)` (`workbench.linear.valve`).
- `linearize_to_folder(model, params, op, out, sweep=...)`: the analysis written as a result folder (the
  function under `workbench linearize`, `workbench.linear.folder`).
- `analyze_point(model, params, op) -> PointAnalysis`, `sweep(model, params, base, spec)`, `margins(loop)`,
  `leak_feature`, `pressure_gain_sensitivity`, `pressure_gain_leak_sensitivity`, `nonlinear_step`,
  `summary_record` (`workbench.linear.analysis`); figures in `workbench.linear.plots`.

The modules `trim` and `linearize` keep their names in this namespace (their functions of the same name are
not re-exported here). The CLI is `workbench linearize` (`workbench.cli.linearize`).
"""

from workbench.linear.analysis import (
    PointAnalysis,
    PointSummary,
    analyze_point,
    leak_feature,
    margins,
    nonlinear_step,
    pressure_gain_leak_sensitivity,
    pressure_gain_sensitivity,
    summary_record,
    sweep,
)
from workbench.linear.folder import linearize_to_folder
from workbench.linear.linearize import DAE
from workbench.linear.spec import OperatingPoint, SweepSpec, parse_at, parse_sweep
from workbench.linear.trim import TrimPoint, leak_flow_at_reference
from workbench.linear.valve import HydraulicMode, ValveCoefficients, hydraulic_mode, valve_coefficients

__all__ = [
    "DAE", "HydraulicMode", "OperatingPoint", "PointAnalysis", "PointSummary", "SweepSpec", "TrimPoint",
    "ValveCoefficients", "analyze_point", "hydraulic_mode", "leak_feature", "linearize_to_folder",
    "leak_flow_at_reference", "margins", "nonlinear_step", "parse_at", "parse_sweep",
    "pressure_gain_leak_sensitivity", "pressure_gain_sensitivity", "summary_record", "sweep", "valve_coefficients",
]
