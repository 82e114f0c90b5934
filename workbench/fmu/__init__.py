"""The calibrated EHSA as an FMI 3.0 model-exchange FMU (`export_fmu`) and the checks of an exported FMU
(`check_fmu`: FMPy's validator, agreement with `workbench.simulation.simulate`, a tunable seal gap)."""

from workbench.fmu.export import FmuResult, export_fmu

__all__ = ["FmuResult", "export_fmu"]
