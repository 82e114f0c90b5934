"""What the oil temperature does to f_HALeak, on the wear campaign of a `phm-fleet` folder (cruise and descent).

Prints the two Markdown tables of docs/FLEET.md, "Oil temperature":

1. per leakage band: the feature's change per K of oil temperature, relative to its mean level, and the
   per-window scatter about the actuator's own leakage trend without and with a linear temperature term (all
   within each actuator and phase);
2. per actuator: the leakage slope S and healthy level H of the raw per-flight feature (a line in the leakage with
   the temperature term of `phm.prognosis.measurement`), and S / H.

    python docs/studies/oil_temperature.py FLEET_DIR
"""

from __future__ import annotations

import sys

import numpy as np

from bench_data.results import read_table

BANDS = ((0.0, 0.8), (0.8, 1.5), (1.5, 3.0), (3.0, 6.5))  # L/min at 270 bar
PHASES = ("cruise", "descent")  # where the diagnosis watches f_HALeak (phm/diagnose_config.py)


def _windows(folder: str):
    f = read_table(f"{folder}/features.parquet",
                   ("actuator", "flight", "campaign", "phase", "oil_temperature_c", "f_HALeak"))
    t = read_table(f"{folder}/truth.parquet", ("actuator", "flight", "campaign", "leak_lpm_270bar"))
    w = f[(f.campaign == "wear") & f.phase.isin(PHASES)].dropna(subset=["f_HALeak"])
    return w.merge(t, on=["actuator", "flight", "campaign"])


def band_table(folder: str) -> str:
    w = _windows(folder)
    lines = ["| leakage at 270 bar (L/min) | windows | f_HALeak per K, of its level | window scatter, without / "
             "with a linear T term |", "|---|---:|---:|---|"]
    for lo, hi in BANDS:
        s = w[(w.leak_lpm_270bar >= lo) & (w.leak_lpm_270bar < hi)].copy()
        keys = ["actuator", "phase"]
        level = s.f_HALeak.mean()
        fd = ((s.f_HALeak - s.groupby(keys).f_HALeak.transform("mean")) / level).to_numpy()
        td = (s.oil_temperature_c - s.groupby(keys).oil_temperature_c.transform("mean")).to_numpy()
        ld = (s.leak_lpm_270bar - s.groupby(keys).leak_lpm_270bar.transform("mean")).to_numpy()
        with_t = np.c_[td, ld]
        c = np.linalg.lstsq(with_t, fd, rcond=None)[0]
        c0 = np.linalg.lstsq(ld[:, None], fd, rcond=None)[0]
        without, with_term = np.std(fd - ld * c0[0]), np.std(fd - with_t @ c)
        lines.append(f"| {lo:g}-{hi:g} | {len(s)} | {100 * c[0]:+.2f} %/K | {100 * without:.1f} % / "
                     f"{100 * with_term:.1f} % |")
    return "\n".join(lines)


def unit_table(folder: str) -> str:
    w = _windows(folder)
    pf = w.groupby(["actuator", "flight"]).agg(y=("f_HALeak", "mean"), T=("oil_temperature_c", "mean"),
                                               x=("leak_lpm_270bar", "first")).reset_index()
    lines = ["| actuator | S (1e-12 m/Pa per L/min) | H (1e-12 m/Pa) | S / H (per L/min) |",
             "|---|---:|---:|---:|"]
    rows = []
    for a, g in pf.groupby("actuator"):
        x, dT, y = g.x.to_numpy(), g["T"].to_numpy() - 40.0, 1e12 * g.y.to_numpy()
        s, h = np.linalg.lstsq(np.c_[x, np.ones_like(x), dT * x, dT], y, rcond=None)[0][:2]
        rows.append((s, h))
        lines.append(f"| {a} | {s:.3f} | {h:.3f} | {s / h:.3f} |")
    s, h = np.array(rows).T
    lines.append(f"| spread (std / mean) | {np.std(s) / np.mean(s):.1%} | {np.std(h) / np.mean(h):.1%} | "
                 f"{np.std(s / h) / np.mean(s / h):.1%} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(band_table(sys.argv[1]))
    print()
    print(unit_table(sys.argv[1]))
