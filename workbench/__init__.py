"""EHSA workbench: the CasADi model of an electro-hydraulic servo-actuator, its simulation and analysis.

Sub-packages: `workbench.model` (the symbolic DAE and its parameter table), `workbench.simulation`,
`workbench.linear`, `workbench.virtual_bench`, and the command line `workbench.cli` (only the entry point imports
it). `docs/API.md` shows each capability driven from Python.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
