"""The Table-1 features of the seed (section 4.1), computed from sensor channels only.

Inputs are the `bench_data.channels` names of the active unit (`spool_position`, `delta_p`, `rod_position`,
`coil_current_1`, `coil_current_2`, `rod_lvdt_v1`, `rod_lvdt_v2`) and the same sensors of the stand-by unit with
the prefix `b_` (`b_rod_position`, `b_delta_p`), sampled uniformly; never a hidden state of the model. The few
constants a feature needs are the unit's *specification* (rated coil current, LVDT excitation), which an ECU knows.

Building block: the moving RMS over 1 s windows (seed 4.1: "each computed on moving windows of 1 s"),
RMS_1s[x](t_k) = sqrt(mean of x^2 over the samples in (t_k - 1 s, t_k]), evaluated at every sample whose window
lies inside the record. A feature window (one row of `features.parquet`) is a stretch of record (a full-fidelity
simulation window of a flight); its feature value is the mean over the window's samples of the per-sample
quantity below. The exact definitions (where Table 1 gives only f(.)):

- `f_SVfb` (feedback-spring fault): AC_1s[x_sv] / AC_1s[i_sv] [m/A], with i_sv = i_1 + i_2 the torque-motor
  current and AC_1s the moving RMS of the deviation from the 1 s moving mean (a null bias shifts both signals'
  means and must not move the servo-valve gain features).
- `f_SVtm` (degraded magnets): AC_1s[i_sv] / AC_1s[x_sv] [A/m].
- `f_SVjpd` (jet-pipe distortion): |mean(i_sv)| over the window / i_max, i_max = 2 x the rated coil current:
  the null bias, the current the loop holds to keep the spool at null.
- `f_SVjpo` (jet-pipe channel blockage): (sum AC_1s[x_sv] / sum AC_1s[i_sv]) / mean(RMS_1s[d x_sv] /
  RMS_1s[d i_sv]), d the first difference over 10 ms: the spool's static over its dynamic gain (~1 healthy). A
  blocked jet pipe has less flow to move the spool, which lags the current: the dynamic gain falls more than
  the static one, while a magnet or spring fault scales both alike.
- `f_LVDT` (winding short): 1 - (V1 + V2) / V_sum, V_sum the specified excitation sum (the V1 + V2 = const
  monitor of a ratiometric LVDT).
- `f_HALeak` (internal leakage): RMS_1s[x_sv] / RMS_1s[dP] at the samples whose whole 1 s RMS window is slow,
  rod speed |x'| <= x'_thr throughout [m/Pa], x' from the rod LVDT by a central difference over 20 ms; NaN when
  no sample qualifies. Why the whole window: the feature is the spool opening that feeds the leak while the rod
  holds its load (seed 4.1), and one manoeuvre inside the 1 s window sets its RMS: on the default fleet a single
  descent window with a re-trim scattered the healthy value 20x (docs/FLEET.md).
- `f_HAsb` (stand-by by-pass blockage): mean RMS_1s[dP_sby] / (mean RMS_1s[x'_sby])^2 [Pa s^2/m^2], the
  stand-by unit's damping-orifice law dP = k x'^2 with k ~ 1 / (orifice area)^2; x'_sby from its rod LVDT.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from bench_data.errors import BadInputError

#: Feature column names, in Table-1 order.
FEATURES: tuple[str, ...] = ("f_SVfb", "f_SVtm", "f_SVjpd", "f_SVjpo", "f_LVDT", "f_HALeak", "f_HAsb")

#: Failure mode of each feature (the truth table's `fault_mode` names).
FEATURE_MODE: dict[str, str] = {
    "f_SVfb": "feedback_spring", "f_SVtm": "magnets", "f_SVjpd": "jet_pipe_distortion",
    "f_SVjpo": "jet_pipe_blockage", "f_LVDT": "lvdt_short", "f_HALeak": "internal_leakage",
    "f_HAsb": "standby_bypass_blockage",
}

#: Sensor channels the features read.
CHANNELS_USED: tuple[str, ...] = ("spool_position", "delta_p", "rod_position", "coil_current_1", "coil_current_2",
                                  "rod_lvdt_v1", "rod_lvdt_v2", "b_rod_position", "b_delta_p")


@dataclass(frozen=True)
class FeatureSpec:
    """Constants of the feature extraction.

    rms_window_s: length of the moving RMS (seed: 1 s). rod_speed_threshold: x'_thr of f_HALeak [m/s].
    rated_current: rated current per coil [A] (i_max = 2 x rated for the two coils). lvdt_sum_voltage: the LVDT's
    specified V1 + V2 [V]. diff_s: the first-difference step of f_SVjpo [s]. speed_diff_s: the central-difference
    span of the rod speeds [s].
    """

    rms_window_s: float = 1.0
    rod_speed_threshold: float = 2.0e-3
    rated_current: float = 10.0e-3
    lvdt_sum_voltage: float = 7.0
    diff_s: float = 0.01
    speed_diff_s: float = 0.02

    def __post_init__(self) -> None:
        for name in ("rms_window_s", "rod_speed_threshold", "rated_current", "lvdt_sum_voltage", "diff_s",
                     "speed_diff_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise BadInputError(name, f"must be positive, got {value!r}")


def moving_rms(x: np.ndarray, n: int) -> np.ndarray:
    """RMS over the trailing `n` samples at each sample k >= n - 1 (length len(x) - n + 1).

    Parameters
    ----------
    x : array
        Samples.
    n : int
        Window length in samples (>= 1).
    """
    x = np.asarray(x, dtype=float)
    if n < 1 or n > x.size:
        raise BadInputError("window", f"needs 1 <= n <= {x.size} samples, got {n}")
    c = np.concatenate([[0.0], np.cumsum(x * x)])
    return np.sqrt(np.maximum((c[n:] - c[:-n]) / n, 0.0))


def moving_ac_rms(x: np.ndarray, n: int) -> np.ndarray:
    """RMS of the deviation from the mean over the trailing `n` samples (the moving standard deviation), same
    alignment as `moving_rms`: sqrt(mean x^2 - (mean x)^2)."""
    x = np.asarray(x, dtype=float)
    if n < 1 or n > x.size:
        raise BadInputError("window", f"needs 1 <= n <= {x.size} samples, got {n}")
    x = x - np.mean(x)  # conditioning of the cumulative sums
    c1 = np.concatenate([[0.0], np.cumsum(x)])
    c2 = np.concatenate([[0.0], np.cumsum(x * x)])
    m1 = (c1[n:] - c1[:-n]) / n
    return np.sqrt(np.maximum((c2[n:] - c2[:-n]) / n - m1 * m1, 0.0))


def central_speed(x: np.ndarray, dt: float, span_s: float) -> np.ndarray:
    """Speed by a central difference over `span_s` (one-sided at the ends), same length as x."""
    x = np.asarray(x, dtype=float)
    h = max(int(round(span_s / (2 * dt))), 1)
    v = np.empty_like(x)
    if x.size <= 2 * h:
        return np.gradient(x, dt)
    v[h:-h] = (x[2 * h:] - x[:-2 * h]) / (2 * h * dt)
    v[:h] = v[h]
    v[-h:] = v[-h - 1]
    return v


def window_features(signals: Mapping[str, np.ndarray], dt: float, spec: FeatureSpec = FeatureSpec()  # noqa: B008
                    ) -> dict[str, float]:
    """Every Table-1 feature of one record (module docstring), from sensor channels sampled every `dt` s.

    Parameters
    ----------
    signals : mapping
        Channel name -> samples (SI); needs `CHANNELS_USED`.
    dt : float
        Sample interval [s].
    spec : FeatureSpec
        Constants of the extraction.

    Returns
    -------
    dict
        Feature name -> value (NaN when undefined, e.g. f_HALeak with no slow sample).
    """
    missing = [c for c in CHANNELS_USED if c not in signals]
    if missing:
        raise BadInputError("signals",
                            f"missing channel {missing[0]!r} (features need {', '.join(CHANNELS_USED)})")
    n = int(round(spec.rms_window_s / dt))
    x_sv = np.asarray(signals["spool_position"], float)
    if n < 2 or n > x_sv.size:
        raise BadInputError("signals", f"a record of {x_sv.size} samples is shorter than the "
                                       f"{spec.rms_window_s:g} s moving-RMS window")
    i_sv = np.asarray(signals["coil_current_1"], float) + np.asarray(signals["coil_current_2"], float)
    dp = np.asarray(signals["delta_p"], float)
    tail = slice(n - 1, None)  # samples with a complete RMS window
    r_x, r_dp = moving_rms(x_sv, n), moving_rms(dp, n)
    ac_x, ac_i = moving_ac_rms(x_sv, n), moving_ac_rms(i_sv, n)
    tiny = np.finfo(float).tiny
    out: dict[str, float] = {}
    out["f_SVfb"] = float(np.mean(ac_x / np.maximum(ac_i, tiny)))
    out["f_SVtm"] = float(np.mean(ac_i / np.maximum(ac_x, tiny)))
    out["f_SVjpd"] = float(abs(np.mean(i_sv[tail])) / (2.0 * spec.rated_current))
    k = max(int(round(spec.diff_s / dt)), 1)
    dx, di = x_sv[k:] - x_sv[:-k], i_sv[k:] - i_sv[:-k]
    if dx.size >= n:
        dyn = moving_rms(dx, n) / np.maximum(moving_rms(di, n), tiny)
        static = np.sum(ac_x[k:]) / max(np.sum(ac_i[k:]), tiny)
        out["f_SVjpo"] = float(static / max(np.mean(dyn), tiny))
    else:
        out["f_SVjpo"] = float("nan")
    v_sum = np.asarray(signals["rod_lvdt_v1"], float) + np.asarray(signals["rod_lvdt_v2"], float)
    out["f_LVDT"] = float(np.mean(1.0 - v_sum[tail] / spec.lvdt_sum_voltage))
    speed = central_speed(np.asarray(signals["rod_position"], float), dt, spec.speed_diff_s)
    fast = (np.abs(speed) > spec.rod_speed_threshold).astype(float)
    slow = moving_rms(fast, n) == 0.0  # no fast sample in the trailing RMS window (exact: sums of 0s and 1s)
    ratio = r_x / np.maximum(r_dp, tiny)
    out["f_HALeak"] = float(np.mean(ratio[slow])) if np.any(slow) else float("nan")
    v_sby = central_speed(np.asarray(signals["b_rod_position"], float), dt, spec.speed_diff_s)
    r_v = moving_rms(v_sby, n)
    r_dps = moving_rms(np.asarray(signals["b_delta_p"], float), n)
    mean_v = float(np.mean(r_v))
    out["f_HAsb"] = float(np.mean(r_dps) / mean_v**2) if mean_v > 0 else float("nan")
    return out


__all__ = ["CHANNELS_USED", "FEATURES", "FEATURE_MODE", "FeatureSpec", "central_speed", "moving_ac_rms",
           "moving_rms", "window_features"]
