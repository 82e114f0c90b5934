"""A small synthetic `phm-fleet` + `phm-diagnosis` folder pair for the prognosis tests (schema of phm/README.md).

Not the physics: the internal leakage of each wear-campaign actuator grows from `leak0` and accelerates (rate
tripling over the life, as abrasive wear of a seal opens a gap whose leakage grows faster than linearly) to reach
the end-of-life leakage of 6 L/min at a known `t_eol_fh`; `f_HALeak` rises linearly with the leakage (the seed's
Figure 7) on a per-actuator healthy level, with window noise (Student t, 5 degrees of freedom: heavier tails than a
Gaussian) and a per-flight disturbance. The fault database holds each actuator's healthy flights and internal
leakages at known levels. The diagnosis is faked from the truth: detection at the first flight whose leakage
passes `detect_lpm`, classified `internal_leakage`.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd

EOL_LPM = 6.0
HALEAK_PER_LPM = 0.08  # relative rise of f_HALeak per L/min at 270 bar
WINDOW_NOISE = 0.015
FLIGHT_NOISE = 0.006


def leak_at(t: np.ndarray, leak0: float, t_eol: float) -> np.ndarray:
    """leak0 + (6 - leak0)(s + s²)/2, s = t / t_eol: 6 L/min at t_eol, the rate three times faster at the end."""
    s = np.asarray(t) / t_eol
    return leak0 + (EOL_LPM - leak0) * 0.5 * (s + s * s)


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def write_pair(root: str | Path, rng: np.random.Generator, *, actuators: int = 3, windows: int = 8,
               detect_lpm: float = 3.0, classify: str = "internal_leakage", fleet_key: str = "fleet_folder",
               past_eol_flights: int = 2, fault_database: bool = True, temperature_effect: float | None = None,
               slope_spread: float = 0.0) -> tuple[Path, Path, dict]:
    """Write `root/fleet` and `root/diagnosis`; returns their paths and the truth (t_eol, leak0, base).

    With `temperature_effect` c [1/K] each flight gets an oil temperature T ~ U(0, 80) degC (column
    `oil_temperature_c`) and the leakage's share of the feature is scaled by 1 + c (T - 40). With `slope_spread`
    s each unit's leakage sensitivity is HALEAK_PER_LPM (1 + s u), u = -1 ... 1 evenly over the units."""
    root = Path(root)
    fleet, diag = root / "fleet", root / "diagnosis"
    fleet.mkdir(parents=True)
    diag.mkdir(parents=True)
    leak0 = rng.uniform(0.2, 0.4, actuators)
    t_eol = rng.uniform(300.0, 420.0, actuators)
    base = 1.0 + 0.1 * rng.standard_normal(actuators)
    sensitivity = HALEAK_PER_LPM * (1.0 + slope_spread * np.linspace(-1.0, 1.0, actuators))
    feats, truth, flights, detections, t_eol_out = [], [], [], [], []

    def add(a, k, campaign, t0, dur, leak_fn, mode):
        tw = t0 + dur * (np.arange(windows) + 1) / windows
        leak_w = leak_fn(tw)
        shared = FLIGHT_NOISE * rng.standard_normal()
        noise = WINDOW_NOISE * rng.standard_t(5, windows) / np.sqrt(5 / 3)
        temp = {} if temperature_effect is None else {"oil_temperature_c": float(rng.uniform(0.0, 80.0))}
        scale = 1.0 + (temperature_effect or 0.0) * (temp.get("oil_temperature_c", 40.0) - 40.0)
        f = base[a] * (1 + sensitivity[a] * leak_w * scale) * (1 + shared + noise)
        for w in range(windows):
            feats.append({"actuator": a, "flight": k, "window": w, "phase": "cruise", "t_fh": float(tw[w]),
                          "campaign": campaign, **temp, "f_HALeak": float(f[w]),
                          "f_SVfb": float(1 + 0.01 * rng.standard_normal())})
        flights.append({"actuator": a, "flight": k, "campaign": campaign, "t_fh_start": t0, "duration_h": dur,
                        "ground_temperature_c": 15.0, "seed": 0})
        leak = float(leak_w[-1])
        truth.append({"actuator": a, "flight": k, "campaign": campaign, "fault_mode": mode,
                      "severity": leak if mode != "healthy" else 0.0, "severity_level": "none",
                      "gap_um": 0.0, "leak_lpm_270bar": leak})
        return leak

    for a in range(actuators):
        t, k, detected, after = 0.0, 0, None, 0
        while after < past_eol_flights:
            dur = float(rng.uniform(6.0, 10.0))
            leak = add(a, k, "wear", t, dur, lambda tw, a=a: leak_at(tw, leak0[a], t_eol[a]),
                       "healthy" if leak_at(t + dur, leak0[a], t_eol[a]) < 1.5 else "internal_leakage")
            t += dur
            k += 1
            if detected is None and leak >= detect_lpm:
                detected = (t, leak)
            if t >= t_eol[a]:
                after += 1
        detections.append({"actuator": a, "t_detect_fh": detected[0], "leak_lpm_270bar_at_detection": detected[1],
                           "predicted_mode": classify})
        t_eol_out.append(float(t_eol[a]))
        levels = [leak0[a]] * 3 + [0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0] if fault_database else []
        for k2, level in enumerate(levels):
            add(a, k2, "faults", 0.0, 8.0, lambda tw, lv=level: np.full(tw.shape, lv),
                "healthy" if k2 < 3 else "internal_leakage")
    pd.DataFrame(feats).to_parquet(fleet / "features.parquet", index=False)
    pd.DataFrame(flights).to_parquet(fleet / "flights.parquet", index=False)
    pd.DataFrame(truth).to_parquet(fleet / "truth.parquet", index=False)
    (fleet / "summary.json").write_text(json.dumps({
        "kind": "phm-fleet", "actuators": actuators, "eol_leak_lpm_270bar": EOL_LPM, "t_eol_fh": t_eol_out,
        "flight_hours_per_actuator": None, "features": ["f_HALeak", "f_SVfb"]}))
    (fleet / "manifest.json").write_text(json.dumps({"kind": "phm-fleet"}))
    summary = {"kind": "phm-diagnosis", "false_alarms": 0, "detections": detections,
               "mean_leakage_at_detection_lpm_270bar": float(np.mean([d[1] for d in [
                   (x["t_detect_fh"], x["leak_lpm_270bar_at_detection"]) for x in detections]]))}
    if fleet_key == "fleet_folder":
        summary["fleet_folder"] = str(fleet)
    elif fleet_key == "fleet.folder":
        summary["fleet"] = {"folder": str(fleet)}
    (diag / "summary.json").write_text(json.dumps(summary))
    inputs = {str(fleet / n): _sha(fleet / n) for n in ("features.parquet", "truth.parquet")}
    (diag / "manifest.json").write_text(json.dumps({"kind": "phm-diagnosis", "inputs": inputs}))
    return fleet, diag, {"t_eol": t_eol_out, "leak0": leak0, "base": base}
