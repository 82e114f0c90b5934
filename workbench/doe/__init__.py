"""Scripted design-of-experiment sweeps of the EHSA model on the sweep engine (`workbench.sweep`).

    from workbench.doe import make_factor, designs, make_sweep, run_doe_to_folder

    supply = make_factor("supply", unit="%", levels=[85, 90, 95, 100])
    load = make_factor("load", unit="%", levels=[0, 30, 60])
    sweep = make_sweep(designs.full_factorial([supply, load]), ["f_HALeak"])
    run_doe_to_folder(sweep, "out/grid")

Modules: `factors` (what varies, with units and bounds), `designs` (pyDOE3 and scipy.stats.qmc designs),
`responses` (built-in and user responses, and the sweep task), `sweepfile` (the TOML sweep file), `run` (the
`doe` result folder), `analysis` (main effects, interactions, response surfaces, Sobol indices) and `plots`.
"""

from workbench.doe import designs
from workbench.doe.factors import Factor, make_factor
from workbench.doe.run import doe_status, read_points, run_doe_to_folder
from workbench.doe.sweepfile import Sweep, load_sweep, make_sweep

__all__ = ["Factor", "Sweep", "designs", "doe_status", "load_sweep", "make_factor", "make_sweep", "read_points",
           "run_doe_to_folder"]
