"""The supply line at the servo-valve's pressure port: a check valve (seed section 2, "an accumulator ensures
that the pressure on the supply line does not drop below a minimum threshold").

A load above stall (or a surface driven by a gust against a nearly closed valve) can push a chamber above the
supply pressure. Without a check valve the metering land P -> chamber then runs backwards and the chamber's oil is
pushed into the supply line; with the inlet check valve of a flight-control actuator's manifold it cannot: the
land passes flow only from the supply to the chamber and the chamber holds its oil (the actuator is then stiff
against the load until the spool opens the chamber to return).

Modelled as a check valve of negligible volume and cracking pressure in series with each supply land: the
pressure drop the land sees is softplus(ps - p_i, 0.1 bar), equal to ps - p_i to rounding above a few bar and
exponentially small for p_i > ps. No accumulator state is needed here: the `supply_pressure` input is the
accumulator-backed line pressure (a flight profile or a bench record gives it as a function of time), and the
valve's flow demand (< 1 L/s) would move a 1 L accumulator precharged at 200 bar by well under a bar over a
manoeuvre; its dynamics are therefore left to the input.
"""

from __future__ import annotations

from workbench.model.smooth import softplus

#: Smoothing width of the check valve (Pa): 0.1 bar, far below the cracking pressures of hydraulic check valves
#: (0.3-1 bar) and below any land drop of interest; above ~3 bar the softplus equals its argument to rounding.
CHECK_VALVE_EPS = 1.0e4


def check_valve_drop(dp_supply_to_chamber):
    """The pressure drop across a supply land behind the inlet check valve: ps - p_i when positive, ~0 when the
    chamber is above supply (no backflow into the supply line)."""
    return softplus(dp_supply_to_chamber, CHECK_VALVE_EPS)
