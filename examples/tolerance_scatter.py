"""Production-tolerance scatter as a Python script: an optimised Latin hypercube over every toleranced
parameter of the servo-valve and the seal (nominal +- 2 sigma of `workbench.model.parameters`), the system
pressure gain as the response, then first-order Sobol indices (given-data estimator). No simulation per point:
a trim and a linearisation (~0.1 s).

    python examples/tolerance_scatter.py out/tolerance_py [--n 64] [--workers 2]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from workbench.doe import designs, make_factor, make_sweep, run_doe_to_folder
from workbench.doe.analysis import analyze_folder
from workbench.model.parameters import ParameterSet, convert

#: The parameters scattered: the jet-pipe stage, the spool and the piston seal.
GROUPS = ("servovalve", "leakage")


def tolerance_factors():
    """One factor per toleranced parameter of GROUPS: nominal +- 2 sigma, clipped to its bounds, in eng units."""
    factors = []
    for par in ParameterSet.nominal():
        if par.group not in GROUPS or par.sigma <= 0 or par.name.startswith("b_"):
            continue
        lo = max(par.value - 2 * par.sigma, par.lower)
        hi = min(par.value + 2 * par.sigma, par.upper)
        unit = "" if par.eng_unit == "dimensionless" else par.eng_unit
        to_eng = (lambda v, p=par: convert(v, p.unit, p.eng_unit)) if unit else float
        factors.append(make_factor(par.name, unit=unit, low=float(to_eng(lo)), high=float(to_eng(hi))))
    return factors


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--n", type=int, default=64)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--scheduler", default=None)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()
    factors = tolerance_factors()
    design = designs.latin_hypercube(factors, args.n, np.random.default_rng(args.seed))
    sweep = make_sweep(design, ["pressure_gain"], name="tolerance scatter", seed=args.seed)
    summary = run_doe_to_folder(sweep, args.out, scheduler=args.scheduler, workers=args.workers,
                                overwrite=args.overwrite)
    print(f"{summary['done']} of {summary['points']} points over {len(factors)} parameters -> {args.out}")
    result = analyze_folder(args.out)
    top = sorted(result["responses"]["pressure_gain"]["sobol"], key=lambda r: -r["S1"])[:5]
    print("largest first-order Sobol indices of the pressure gain:")
    for row in top:
        print(f"  {row['factor']:32s} {row['S1']:.3f}")


if __name__ == "__main__":  # the local cluster's worker processes re-import this file
    main()
