"""Multi-experiment grey-box identification of the EHSA model against bench runs.

From Python (docs/API.md)::

    from identification import Calibrator, WindowSpec, fit_to_folder, read_runs, run_files

    runs = read_runs(run_files(["bench_data/reference"]))
    cal = Calibrator(params=["valve_discharge_coefficient", "h_leak"], holdout=["s095_l30_q0p00"],
                     window=WindowSpec(lengths_s=(1.0,), rate_hz=50.0)).fit(runs)
    cal.estimates_, cal.confidence_intervals_, cal.leakage_
    fit_to_folder(runs, cal, "out/fit")   # what `workbench fit` writes
"""

from identification.calibrator import CalibrationResult, Calibrator, ParameterEstimate, WindowSpec
from identification.config import load_fit_config
from identification.data import RunData, read_runs, run_files
from identification.leakage import LeakageEstimate
from identification.params import CalibratableModel, ParameterTable
from identification.report import fit_to_folder
from identification.simulator import IntegratorOptions

__all__ = [
    "CalibratableModel", "CalibrationResult", "Calibrator", "IntegratorOptions", "LeakageEstimate",
    "ParameterEstimate", "ParameterTable", "RunData", "WindowSpec", "fit_to_folder", "load_fit_config",
    "read_runs", "run_files",
]
