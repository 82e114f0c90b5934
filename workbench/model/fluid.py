"""Fluid properties of MIL-PRF-83282 as functions of temperature and pressure (seed section 3.1, issue item 9).

- density: linear thermal expansion about the reference temperature;
- kinematic viscosity: Walther's equation (ASTM D341), log10(log10(nu_cSt + 0.7)) = A - B*log10(T), with A and B
  fixed by the two catalogue points at 40 and 100 degC (so both are parameters that calibration can move);
- effective bulk modulus: liquid modulus rising linearly with pressure and falling with temperature, in series
  with the entrained air, whose volume fraction follows the polytropic law (Merritt 1967 section 2.6; the usual
  "effective bulk modulus with air" of e.g. Yu, Chen, Lu 1994). The air term makes the fluid soft near zero
  absolute pressure, which keeps the chamber pressures positive without a cavitation switch.
"""

from __future__ import annotations

import math

import casadi as ca

from workbench.model.smooth import smax

_LOG10 = math.log(10.0)
_T40 = 313.15  # K, the catalogue temperature of oil_viscosity_40C
_T100 = 373.15  # K, the catalogue temperature of oil_viscosity_100C


def _log10(x):
    return ca.log(x) / _LOG10


def _walther(nu_si):
    """W = log10(log10(nu[cSt] + 0.7))."""
    return _log10(_log10(nu_si * 1e6 + 0.7))


def kinematic_viscosity(T, P):
    """Kinematic viscosity [m^2/s] at oil temperature T [K] (ASTM D341 through the 40/100 degC points)."""
    w40, w100 = _walther(P["oil_viscosity_40C"]), _walther(P["oil_viscosity_100C"])
    B = (w40 - w100) / (_log10(_T100) - _log10(_T40))
    A = w40 + B * _log10(_T40)
    w = A - B * _log10(T)
    return (10.0 ** (10.0 ** w) - 0.7) * 1e-6


def density(T, P):
    """Density [kg/m^3] at temperature T [K] (pressure effect on density neglected in the orifice laws)."""
    return P["oil_density_ref"] * (1.0 - P["oil_thermal_expansion"] * (T - P["oil_temperature_ref"]))


def dynamic_viscosity(T, P):
    return kinematic_viscosity(T, P) * density(T, P)


def bulk_modulus(p, T, P):
    """Effective bulk modulus [Pa] at absolute pressure p [Pa] and temperature T [K], entrained air included.

    beta_l = beta_0 (1 + m (p - p_atm)/beta_0) (1 - k_T (T - T_ref));
    air volume fraction at p: X = X0 (p_atm/p)^(1/n) (isothermal-to-adiabatic polytropic n);
    1/beta_e = (1 - X)/beta_l + X/(n p).
    The pressure is floored smoothly at 1 kPa so the expression stays finite if a chamber is drawn to vacuum.
    """
    p_atm = P["atmospheric_pressure"]
    ps = smax(p, 1.0e3, 1.0e3)
    beta_l = (P["bulk_modulus_ref"] + P["bulk_modulus_pressure_slope"] * (ps - p_atm)) * (
        1.0 - P["bulk_modulus_temperature_coeff"] * (T - P["oil_temperature_ref"]))
    n = P["air_polytropic_index"]
    X = P["air_fraction"] * (p_atm / ps) ** (1.0 / n)
    return 1.0 / ((1.0 - X) / beta_l + X / (n * ps))
