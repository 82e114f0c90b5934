"""Smooth replacements for abs, max, sign, saturation and dead-zone.

Every function here is C-infinity, so the DAE stays differentiable for IDAS/CVODES Newton iterations, for the
rootfinder that eliminates the leakage flow, and for the sensitivities used in calibration and linearisation.
The functions accept CasADi SX/MX/DM as well as Python floats (they only use `casadi` elementwise operators).
Each takes an explicit smoothing width `eps` in the units of its argument, chosen by the caller from the
physics (e.g. 0.1 mm/s for a friction velocity), never a hidden global.
"""

from __future__ import annotations

import casadi as ca


def sabs(x, eps):
    """|x| smoothed as sqrt(x^2 + eps^2) (>= eps at x = 0; use where a strictly positive value is wanted)."""
    return ca.sqrt(x * x + eps * eps)


def sabs0(x, eps):
    """|x| smoothed as x*tanh(x/eps): exactly 0 at x = 0, error < 0.28*eps (use where |x| = 0 must give 0)."""
    return x * ca.tanh(x / eps)


def ramp(x, eps):
    """max(x, 0) smoothed by a hyperbola: 0.5*(x + sqrt(x^2 + eps^2)); error eps/2 at 0, ~eps^2/(4|x|) away."""
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


def softplus(x, eps):
    """max(x, 0) smoothed as eps*log(1 + exp(x/eps)): error eps*ln2 at 0 but exponentially small away from it
    (for contact laws, where the hyperbolic ramp's eps^2/(4|x|) tail would leave a force far from contact).
    Written with fmax/fabs so exp never overflows; the function and its derivative are continuous."""
    r = x / eps
    return eps * (ca.fmax(r, 0.0) + ca.log1p(ca.exp(-ca.fabs(r))))


def smax(a, b, eps):
    """max(a, b) smoothed: b + ramp(a - b)."""
    return b + ramp(a - b, eps)


def ssign(x, eps):
    """sign(x) smoothed as tanh(x/eps)."""
    return ca.tanh(x / eps)


def ssat(x, limit, n: int = 8):
    """Smooth saturation x / (1 + |x/limit|^n)^(1/n): slope 1 at 0, -> +-limit, < 1e-3 relative error below
    half the limit for n = 8 (unlike tanh, which is already 8 % low at half the limit)."""
    r = x / limit
    return x / (1.0 + (r * r) ** (n / 2)) ** (1.0 / n)


def dead_zone(x, width, eps):
    """Dead-zone of half-width `width`: 0 inside +-width, x -+ width outside, corners rounded over eps."""
    return ramp(x - width, eps) - ramp(-x - width, eps)


def smooth_step(x, x0, width):
    """Logistic step from 0 (x << x0) to 1 (x >> x0) over about +-2*width."""
    return 0.5 * (1.0 + ca.tanh((x - x0) / width))


def signed_sqrt(x, eps):
    """sign(x)*sqrt(|x|) with a linear core of width eps: x / (x^2 + eps^2)^(1/4)."""
    return x / (x * x + eps * eps) ** 0.25


def soft_clip(x, limit, eps):
    """Clip to +-limit with softplus corners of width eps: the excess over the limit is exponentially small
    (not algebraically, as for `ssat`) below it, so an anti-wind-up term driven by the excess vanishes at any
    unsaturated operating point."""
    return x - (softplus(x - limit, eps) - softplus(-x - limit, eps))
