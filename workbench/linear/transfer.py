"""The servo-actuator's transfer functions at a trim point, each a named SISO `control.StateSpace`.

Each is the linearised model with a piece of the loop cut out by state surgery (see `linearize.reduce`):

- `current_to_spool`: coil current (both coils driven together, A each) -> spool position (m): torque motor,
  jet pipe and second stage, with the controller cut off and the rod held;
- `spool_to_delta_p_blocked`: spool position (m) -> p1 - p2 (Pa) with the rod held at its trim position
  (the blocked-port test of a servo-valve on an actuator); its DC gain is the system's pressure gain,
  leakage included;
- `spool_to_rod_velocity`: spool position -> rod velocity (m/s): flow gain over area, and the hydraulic mode;
- `closed_loop`: position command -> rod position, the whole loop;
- `load_compliance`: load force (N) -> rod position (m) in closed loop; its inverse is the dynamic stiffness;
- `loop_transfer`: the open position loop, broken at the error (see its docstring).
"""

from __future__ import annotations

from typing import Any

import control as ct
import numpy as np

from bench_data.errors import ComputationError
from workbench.linear import roles
from workbench.linear.linearize import linearize, prune


def _names(model: Any, *role_names: str, required: bool = True) -> list[str]:
    out = []
    for role in role_names:
        k = roles.state(model, role, required=required)
        if k >= 0:
            out.append(model.state_names[k])
    return out


def _output_name(model: Any, role: str) -> str:
    """An output for `role`, or the state playing it (rod velocity may be a state, not a bench channel)."""
    k = roles.output(model, role, required=False)
    if k >= 0:
        return model.output_names[k]
    return model.state_names[roles.state(model, role)]


def current_to_spool(model: Any, tp: Any) -> ct.StateSpace:
    """With the rod held (the valve on blocked ports, as on a valve test stand): otherwise the free rod's
    position, a marginal integrator once the loop is cut, leaks into the spool through the flow forces."""
    coils = _names(model, "coil_current_1") + _names(model, "coil_current_2", required=False)
    return linearize(
        model, tp, drive={c: "coil_current" for c in coils}, hold=_names(model, "rod_position", "rod_velocity"),
        inputs=["coil_current"], outputs=[_output_name(model, "spool_position")], minimal=True,
        name="current_to_spool",
    )


def _spool_driven(model: Any) -> tuple[dict[str, str], list[str]]:
    spool = _names(model, "spool_position")[0]
    return {spool: "spool_position_in"}, _names(model, "spool_velocity", required=False)


def spool_to_delta_p_blocked(model: Any, tp: Any) -> ct.StateSpace:
    drive, hold = _spool_driven(model)
    hold += _names(model, "rod_position", "rod_velocity")
    return linearize(
        model, tp, drive=drive, hold=hold, inputs=["spool_position_in"],
        outputs=[_output_name(model, "delta_p")], minimal=True, name="spool_to_delta_p_blocked",
    )


def spool_to_rod_velocity(model: Any, tp: Any) -> ct.StateSpace:
    drive, hold = _spool_driven(model)
    return linearize(
        model, tp, drive=drive, hold=hold, inputs=["spool_position_in"],
        outputs=[_output_name(model, "rod_velocity")], minimal=True, name="spool_to_rod_velocity",
    )


def _input(model: Any, role: str) -> str:
    return model.input_names[roles.input_(model, role)]


def closed_loop(model: Any, tp: Any, output_role: str = "rod_position") -> ct.StateSpace:
    return linearize(
        model, tp, inputs=[_input(model, "position_command")], outputs=[_output_name(model, output_role)],
        minimal=True, name=f"command_to_{output_role}",
    )


def load_compliance(model: Any, tp: Any) -> ct.StateSpace:
    return linearize(
        model, tp, inputs=[_input(model, "load_force")], outputs=[_output_name(model, "rod_position")],
        minimal=True, name="load_to_rod_position",
    )


def dynamic_stiffness(model: Any, tp: Any, omega: np.ndarray) -> np.ndarray:
    """|F / x| (N/m) of the closed loop against the load at `omega` (rad/s), from python-control's response."""
    response = ct.frequency_response(load_compliance(model, tp), omega)
    return 1.0 / np.abs(np.asarray(response.complex).ravel())


def loop_transfer(model: Any, tp: Any) -> ct.StateSpace:
    """The open position loop L(s) = (position measured) / (position error), broken at the error.

    The controller acts on e = command - measured position, so the closed loop is A = A_ol - B_r C_m (B_r: how
    the command enters, C_m: the measured position). Hence A_ol = A + B_r C_m, and L = (A_ol, B_r, C_m, 0)
    reproduces the closed loop under unit negative feedback exactly (checked in the tests), without a second
    realisation of the controller. Valid while the command enters only through the error (no feed-forward).
    """
    cmd, meas = _input(model, "position_command"), _output_name(model, "rod_position")
    T = linearize(model, tp, inputs=[cmd], outputs=[meas], name="closed")
    A, B, C, D = (np.asarray(m) for m in (T.A, T.B, T.C, T.D))
    if np.any(np.abs(D) > 0):
        raise ComputationError("the measured position feeds through from the command: cannot break the loop")
    L = ct.ss(A + B @ C, B, C, D, states=T.state_labels, inputs=["position_error"], outputs=[meas], name="loop")
    keep = prune(np.asarray(L.A), np.asarray(L.B), np.asarray(L.C))
    return ct.ss(
        L.A[np.ix_(keep, keep)], L.B[keep], L.C[:, keep], L.D, states=[L.state_labels[i] for i in keep],
        inputs=["position_error"], outputs=[meas], name="loop_transfer",
    )
