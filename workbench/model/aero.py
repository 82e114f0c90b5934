"""Surface aerodynamics (seed section 3.1): hinge moment from dynamic pressure, hinge-moment coefficients, angle of
attack and a vertical gust, plus a Dryden gust generator (MIL-F-8785C) for scenario inputs.

Hinge moment M_h = q S c (Ch0 + Ch_alpha (alpha + w_g/V) + Ch_delta delta), positive in the direction of positive
surface deflection (actuator extension); with Ch_delta < 0 it is restoring. The gust enters as the input
`gust_velocity` (already shaped); `dryden_vertical_gust` produces such a series from a seeded Generator.
"""

from __future__ import annotations

import numpy as np

from workbench.model.smooth import softplus


def hinge_moment(q_dyn, airspeed, alpha, w_gust, delta, P):
    v = 1.0 + softplus(airspeed - 1.0, 0.5)  # airspeed floored at ~1 m/s, exact above a few m/s
    alpha_eff = alpha + w_gust / v
    ch = P["hinge_moment_coeff_0"] + P["hinge_moment_coeff_alpha"] * alpha_eff \
        + P["hinge_moment_coeff_delta"] * delta
    return q_dyn * P["surface_area"] * P["surface_chord"] * ch


def dryden_vertical_gust(rng: np.random.Generator, duration: float, dt: float, airspeed: float,
                         altitude: float, sigma: float) -> np.ndarray:
    """Vertical Dryden gust w_g [m/s] on a grid of step dt, with standard deviation sigma: unit-intensity white
    noise through H(s) = sigma sqrt(L/V) (1 + sqrt(3) L s / V) / (1 + L s / V)^2 (the MIL-F-8785C spectrum
    sigma^2 (L/pi) (1 + 3 (L Omega)^2) / (1 + (L Omega)^2)^2; the handbook's sqrt(L/(pi V)) gain assumes white
    noise of intensity pi), low-altitude scale L_w = h (h in m, floored at 10 m), discretised by the bilinear
    transform."""
    from scipy import signal

    L = max(float(altitude), 10.0)
    V = max(float(airspeed), 1.0)
    tau = L / V
    num = sigma * np.sqrt(tau) * np.array([np.sqrt(3.0) * tau, 1.0])
    den = np.array([tau * tau, 2.0 * tau, 1.0])
    b, a = signal.bilinear(num, den, fs=1.0 / dt)
    n = int(round(duration / dt)) + 1
    white = rng.standard_normal(n) / np.sqrt(dt)  # unit-intensity continuous white noise
    return signal.lfilter(b, a, white)
