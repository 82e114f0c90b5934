"""Multi-experiment grey-box identification of the EHSA model against bench runs.

From Python::

    from identification import Calibrator, WindowSpec, fit_to_folder, read_runs, run_files

    runs = read_runs(run_files(["bench_data/reference"]))
    cal = Calibrator(params=["valve_discharge_coefficient", "h_leak"], holdout=["s095_l30_q0p00"],
                     window=WindowSpec(lengths_s=(1.0,), rate_hz=50.0)).fit(runs)
    cal.estimates_, cal.confidence_intervals_, cal.leakage_
    fit_to_folder(runs, cal, "out/fit")   # what `workbench fit` writes

The names are loaded on first use, so `import identification` stays light (CasADi is imported by the first
name that needs it).
"""

from __future__ import annotations

from bench_data.lazy import lazy_getattr

#: public name -> module that defines it
_WHERE = {
    "Calibrator": "identification.calibrator",
    "CalibrationResult": "identification.calibrator",
    "ParameterEstimate": "identification.calibrator",
    "WindowSpec": "identification.calibrator",
    "IntegratorOptions": "identification.simulator",
    "LeakageEstimate": "identification.leakage",
    "CalibratableModel": "identification.params",
    "ParameterTable": "identification.params",
    "RunData": "identification.data",
    "read_runs": "identification.data",
    "run_files": "identification.data",
    "fit_to_folder": "identification.report",
    "load_fit_config": "identification.config",
}

__all__ = sorted(_WHERE)

__getattr__ = lazy_getattr(__name__, _WHERE)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
