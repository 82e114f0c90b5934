"""Airframe attachment motion z(t) of Eq. 4: the vibration of the structure that carries the actuator's cylinder.

The seed (section 3.1) models the airframe-side attachment as a spring-damper (k_s, c_s) "to also model the effects
of the vibrations induced on the actuator by the airframe"; the model's inputs `attachment_displacement` (z) and
`attachment_velocity` (z') drive it. What z means here: the motion of the attachment point *relative to the
surface's hinge line* (a rigid-body motion of the whole wing moves hinge and attachment together and is not seen
by the actuator), i.e. the local structural vibration of the backup structure.

The spectrum: a flat acceleration PSD S_a [g^2/Hz] between f_low and f_high (the shape of the standard random
vibration curves for equipment on fixed-wing turbojet aircraft, RTCA DO-160G section 8), so the displacement PSD
is S_z(f) = S_a g0^2 / (2 pi f)^4 and its variance

    sigma_z^2 = S_a g0^2 / (2 pi)^4 * (f_low^-3 - f_high^-3) / 3.

The levels (in `workbench.simulation.flight`) are plausible estimates for the relative motion: 2e-5 g^2/Hz in
cruise (sigma_z ~ 20 um) up to 2e-4 g^2/Hz on the runway (~ 64 um), far below DO-160's qualification levels, which
are absolute accelerations of the equipment. The band is 10-60 Hz: below 10 Hz the wing's modes move hinge and
attachment together; above 60 Hz the displacement is below 5 um rms at these levels (7 % of the band's: the PSD
of z falls as f^-4), and each octave more makes the integrator resolve the seal friction's stick-slip at every
zero crossing of the rod-cylinder velocity (measured: 10-150 Hz took 35 % more steps than 10-60 Hz at equal
sigma_z).

A realisation is a sum of cosines (Rice's method) on log-spaced lines with random phases: z and z' are then exact
analytic functions of time, so any window of a flight can be evaluated on its own and a longer window extends a
shorter one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G0 = 9.80665  # m/s^2, standard gravity (ISO 80000-3)


def displacement_variance(psd_g2_per_hz: float, f_low: float, f_high: float) -> float:
    """Variance [m^2] of z for a flat acceleration PSD `psd_g2_per_hz` between `f_low` and `f_high` [Hz]."""
    return psd_g2_per_hz * G0**2 / (2.0 * math.pi) ** 4 * (f_low**-3 - f_high**-3) / 3.0


@dataclass(frozen=True)
class AttachmentVibration:
    """One realisation of z(t): amplitudes [m], frequencies [Hz] and phases [rad] of its cosine lines."""

    amplitudes: np.ndarray
    frequencies: np.ndarray
    phases: np.ndarray

    def displacement(self, t: np.ndarray) -> np.ndarray:
        """z(t) [m]."""
        arg = 2.0 * np.pi * np.outer(np.asarray(t, float), self.frequencies) + self.phases
        return np.cos(arg) @ self.amplitudes

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """z'(t) [m/s], the exact derivative of `displacement`."""
        arg = 2.0 * np.pi * np.outer(np.asarray(t, float), self.frequencies) + self.phases
        return -np.sin(arg) @ (self.amplitudes * 2.0 * np.pi * self.frequencies)

    @property
    def variance(self) -> float:
        """Variance of z [m^2] of this realisation (sum of a_k^2 / 2)."""
        return float(0.5 * np.sum(self.amplitudes**2))


def attachment_vibration(rng: np.random.Generator, psd_g2_per_hz: float, f_low: float = 10.0,
                         f_high: float = 60.0, lines: int = 32) -> AttachmentVibration:
    """A realisation of the attachment vibration with a flat acceleration PSD [g^2/Hz] on [f_low, f_high] Hz.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the line frequencies' jitter and of the phases.
    psd_g2_per_hz : float
        Acceleration power spectral density, one-sided, in g0^2/Hz (0 gives z = 0).
    f_low, f_high : float
        Band edges [Hz].
    lines : int
        Number of cosine lines, log-spaced with a random position inside each band (no common period).

    Returns
    -------
    AttachmentVibration
        z(t) and z'(t) as sums of cosines with a_k = sqrt(2 S_z(f_k) df_k).
    """
    if not 0.0 < f_low < f_high:
        raise ValueError("need 0 < f_low < f_high")
    edges = np.geomspace(f_low, f_high, lines + 1)
    freqs = edges[:-1] + rng.uniform(size=lines) * np.diff(edges)
    phases = rng.uniform(0.0, 2.0 * np.pi, size=lines)
    # exact band power of each line's band: the integral of S_z over it
    power = psd_g2_per_hz * G0**2 / (2.0 * np.pi) ** 4 * (edges[:-1] ** -3 - edges[1:] ** -3) / 3.0
    return AttachmentVibration(np.sqrt(2.0 * power), freqs, phases)
