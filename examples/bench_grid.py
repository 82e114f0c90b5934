"""The seed's bench grid as a Python script: supply 85/90/95/100 % x load 0/30/60 % x leakage 0-3 L/min,
f_HALeak as the response (Actuators 2021, 10, 215, sections 3.2 and 4.2; Figure 7: the feature against the
leakage). The same sweep as `bench_grid.toml`; a few minutes on 2 cores.

    python examples/bench_grid.py out/bench_grid_py [--workers 2] [--scheduler tcp://HOST:PORT]

Rerun the same command after an interruption: the finished points are skipped.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from workbench.doe import designs, make_factor, make_sweep, read_points, run_doe_to_folder
from workbench.doe.analysis import analyze_folder


def bench_grid_sweep():
    """48 points: the seed's supply and load levels and four internal-leakage levels (L/min at 270 bar)."""
    factors = [
        make_factor("supply", unit="%", levels=[85, 90, 95, 100]),  # of nominal supply (seed 3.2: 85-100 %)
        make_factor("load", unit="%", levels=[0, 30, 60]),  # of stall (seed 4.2: no load, 30 %, 60 %)
        make_factor("leakage", unit="L/min", levels=[0, 1, 2, 3]),  # seed: detected at 3.03 L/min on average
    ]
    return make_sweep(designs.full_factorial(factors), ["f_HALeak", "leak_270bar", "tracking_error"],
                      name="bench grid", scenario="leak-check", duration_s=5.0,
                      options={"window_s": "1 s", "speed_threshold": "2 mm/s", "settle_s": "1 s"})


def feature_figure(table):
    """f_HALeak against the leakage, one line per supply level, one panel per load (the seed's Figure 7)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loads = sorted(table["load"].unique())
    fig, axes = plt.subplots(1, len(loads), figsize=(4 * len(loads), 3.4), sharey=True, squeeze=False)
    for ax, load in zip(axes[0], loads, strict=True):
        for supply, group in table[table["load"] == load].groupby("supply"):
            g = group.sort_values("leakage")
            ax.plot(g["leakage"], g["f_HALeak"] * 1e12, "o-", label=f"{supply:g} % supply")
        ax.set_title(f"load {load:g} % of stall")
        ax.set_xlabel("internal leakage at 270 bar [L/min]")
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel("f_HALeak [um/MPa]")  # 1 m/Pa = 1e12 um/MPa
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    return fig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--scheduler", default=None)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()
    summary = run_doe_to_folder(bench_grid_sweep(), args.out, scheduler=args.scheduler, workers=args.workers,
                                overwrite=args.overwrite)
    print(f"{summary['done']} of {summary['points']} points done, {summary['failed']} failed -> {args.out}")
    analyze_folder(args.out)
    fig = feature_figure(read_points(args.out))
    for ext in ("svg", "png"):
        fig.savefig(args.out / "analysis" / f"f_HALeak_vs_leakage.{ext}", dpi=150, bbox_inches="tight")
    print(f"figures in {args.out / 'analysis'}")


if __name__ == "__main__":  # the local cluster's worker processes re-import this file
    main()
