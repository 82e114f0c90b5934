"""Where the leakage shows: f_HALeak per flight phase on the wear campaign of a `phm-fleet` folder.

Per phase: the fraction of windows where the feature is defined and, per actuator, the slope of the per-window
feature against the leakage over the scatter about that line (median over the actuators). Prints the Markdown
table of docs/FLEET.md, "Where the leakage shows":

    python docs/studies/leakage_phases.py FLEET_DIR
"""

from __future__ import annotations

import sys

import numpy as np

from bench_data.results import read_table

PHASES = ("takeoff", "climb", "cruise", "descent", "approach", "landing")


def phase_table(folder: str) -> str:
    f = read_table(f"{folder}/features.parquet", ("actuator", "flight", "campaign", "phase", "f_HALeak"))
    t = read_table(f"{folder}/truth.parquet", ("actuator", "flight", "campaign", "leak_lpm_270bar"))
    w = f[f.campaign == "wear"].merge(t, on=["actuator", "flight", "campaign"])
    lines = ["| phase | windows | f_HALeak defined | slope (1e-12 m/Pa per L/min) | scatter (1e-12 m/Pa) | "
             "slope / scatter (per L/min) |", "|---|---|---|---|---|---|"]
    for ph in PHASES:
        g = w[w.phase == ph]
        ratios, slopes, scatters = [], [], []
        for _, h in g.groupby("actuator"):
            h = h[np.isfinite(h.f_HALeak)]
            if len(h) < 10:  # too few windows for a line
                continue
            c = np.polyfit(h.leak_lpm_270bar, h.f_HALeak, 1)
            scatter = np.std(h.f_HALeak - np.polyval(c, h.leak_lpm_270bar), ddof=2)
            slopes.append(c[0])
            scatters.append(scatter)
            ratios.append(c[0] / scatter)
        defined = f"{100 * np.isfinite(g.f_HALeak).mean():.0f} %"
        if ratios:
            lines.append(f"| {ph} | {len(g)} | {defined} | {1e12 * np.median(slopes):.2f} | "
                         f"{1e12 * np.median(scatters):.2f} | {np.median(ratios):.2f} |")
        else:
            lines.append(f"| {ph} | {len(g)} | {defined} | - | - | - |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(phase_table(sys.argv[1]))
