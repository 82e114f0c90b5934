"""Surface aerodynamics (seed section 3.1): hinge moment from dynamic pressure, hinge-moment coefficients, angle of
attack and a vertical gust, plus a Dryden gust generator (MIL-F-8785C) for scenario inputs.

Hinge moment M_h = q S c (Ch0 + Ch_alpha (alpha + w_g/V) + Ch_delta delta), positive in the direction of positive
surface deflection (actuator extension); with Ch_delta < 0 it is restoring. The gust enters as the input
`gust_velocity` (already shaped); `dryden_vertical_gust` produces such a series from a seeded Generator.
"""

from __future__ import annotations

import numpy as np

from workbench.model.smooth import smax


def hinge_moment(q_dyn, airspeed, alpha, w_gust, delta, P):
    v = smax(airspeed, 1.0, 1.0)
    alpha_eff = alpha + w_gust / v
    ch = P["hinge_moment_coeff_0"] + P["hinge_moment_coeff_alpha"] * alpha_eff \
        + P["hinge_moment_coeff_delta"] * delta
    return q_dyn * P["surface_area"] * P["surface_chord"] * ch


def dryden_vertical_gust(rng: np.random.Generator, duration: float, dt: float, airspeed: float,
                         altitude: float, sigma: float) -> np.ndarray:
    """Vertical Dryden gust w_g [m/s] on a grid of step dt: white noise through
    H(s) = sigma sqrt(L/(pi V)) (1 + sqrt(3) L s / V) / (1 + L s / V)^2 with the low-altitude scale
    L_w = h (MIL-F-8785C, h in m, floored at 10 m), discretised by the bilinear transform."""
    from scipy import signal

    L = max(float(altitude), 10.0)
    V = max(float(airspeed), 1.0)
    tau = L / V
    num = sigma * np.sqrt(L / (np.pi * V)) * np.array([np.sqrt(3.0) * tau, 1.0])
    den = np.array([tau * tau, 2.0 * tau, 1.0])
    b, a = signal.bilinear(num, den, fs=1.0 / dt)
    n = int(round(duration / dt)) + 1
    white = rng.standard_normal(n) / np.sqrt(dt)  # unit-intensity continuous white noise
    return signal.lfilter(b, a, white)
