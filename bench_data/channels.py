"""The channel vocabulary of a bench run: name, SI unit, engineering unit for display, and meaning.

Every reader maps a rig's own channel names onto these (through a channel map) and every simulation writes
these names, so a simulated run and a measured run are interchangeable. Units inside are SI.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Channel:
    name: str
    si_unit: str  # unit of the stored values (pint spelling)
    eng_unit: str  # unit shown in tables and plots
    description: str


_CHANNELS = [
    Channel("time", "s", "s", "sample time from the start of the run"),
    Channel("position_command", "m", "mm", "rod position command from the controller"),
    Channel("rod_position", "m", "mm", "actuator rod position (rod LVDT)"),
    Channel("spool_position", "m", "mm", "servo-valve main-stage spool position (spool LVDT)"),
    Channel("p1", "Pa", "bar", "absolute pressure in chamber 1 (extension side, larger area)"),
    Channel("p2", "Pa", "bar", "absolute pressure in chamber 2 (retraction side)"),
    Channel("delta_p", "Pa", "bar", "differential pressure p1 - p2 (differential-pressure sensor)"),
    Channel("supply_pressure", "Pa", "bar", "absolute supply pressure at the actuator inlet"),
    Channel("return_pressure", "Pa", "bar", "absolute return pressure at the actuator outlet"),
    Channel("coil_current_1", "A", "mA", "servo-valve torque-motor coil current, lane 1"),
    Channel("coil_current_2", "A", "mA", "servo-valve torque-motor coil current, lane 2"),
    Channel("mode_valve_position", "m", "mm", "mode-valve spool position (mode-valve LVDT)"),
    Channel("load_force", "N", "kN", "external load force on the rod (positive resists extension)"),
    Channel("oil_temperature", "K", "degC", "hydraulic oil temperature"),
    Channel("bypass_flow", "m^3/s", "L/min", "flow through the bench's leakage restrictor (flowmeter)"),
    Channel("rod_lvdt_v1", "V", "V", "rod LVDT secondary winding 1 voltage"),
    Channel("rod_lvdt_v2", "V", "V", "rod LVDT secondary winding 2 voltage"),
]

#: name -> Channel, in the canonical order.
CHANNELS: dict[str, Channel] = {c.name: c for c in _CHANNELS}

#: channels that do not pass through a sensor and the acquisition's analog anti-alias filter: the controller's
#: own digital signals. Every other channel is measured (calibration error, noise, filter delay).
DIGITAL_CHANNELS: frozenset[str] = frozenset({"time", "position_command"})
