"""The supply line at the servo-valve's pressure port: a check valve (seed section 2, "an accumulator ensures
that the pressure on the supply line does not drop below a minimum threshold").

A load above stall (or a surface driven by a gust against a nearly closed valve) can push a chamber above the
supply pressure. Without a check valve the metering land P -> chamber then runs backwards and the chamber's oil is
pushed into the supply line; with the inlet check valve of a flight-control actuator's manifold it cannot: the
land passes flow only from the supply to the chamber and the chamber holds its oil (the actuator is then stiff
against the load until the spool opens the chamber to return).

Modelled as a check valve of negligible volume and cracking pressure in series with each supply land: the
pressure drop the land sees is dp (1 + tanh(dp / 0.1 bar)) / 2, dp = ps - p_i: exactly 0 at dp = 0 (a blocked
port still settles at the supply pressure), equal to dp to rounding above a few bar, and exponentially small for
p_i > ps (at most 0.07 x 0.1 bar of reverse drop, near p_i - ps = 0.05 bar). Switched on by
`ModelConfig(supply_check_valve=True)` (the fleet's flights).

No accumulator state is needed here: the `supply_pressure` input is the accumulator-backed line pressure (a flight
profile or a bench record gives it as a function of time), and the valve's flow demand (< 1 L/s) would move a 1 L
accumulator precharged at 200 bar by well under a bar over a manoeuvre; its dynamics are therefore left to the
input.
"""

from __future__ import annotations

import casadi as ca

#: Smoothing width of the check valve (Pa): 0.1 bar, far below the cracking pressures of hydraulic check valves
#: (0.3-1 bar) and below any land drop of interest; above ~3 bar the drop equals its argument to rounding.
CHECK_VALVE_EPS = 1.0e4


def check_valve_drop(dp_supply_to_chamber):
    """The pressure drop across a supply land behind the inlet check valve: ps - p_i when positive, ~0 when the
    chamber is above supply (no backflow into the supply line), exactly 0 at equal pressures."""
    dp = dp_supply_to_chamber
    return 0.5 * dp * (1.0 + ca.tanh(dp / CHECK_VALVE_EPS))
