"""Failure prognosis (seed section 5.2): SIR particle filter, RLS-tuned state model, KDE measurement model, RUL.

| module | holds |
|---|---|
| `resampling` | `systematic`, `stratified`, `residual`, `multinomial`: `scheme(weights, rng) -> indices` |
| `filter` | `SIRFilter`, the vectorised SIR particle filter for any model |
| `rls` | `RecursiveLeastSquares` with a forgetting factor |
| `state` | `RLSDegradationModel`, the time-dependent linear severity model tuned by RLS, σ re-estimated |
| `measurement` | `KDEMeasurementModel`, y = f(x) + ν with ν a kernel density of the fit's residuals |
| `rul` | `predict_rul`: long-term prediction with noise compensation, RUL distribution, risk of failure |
| `track` | `track_and_predict`: one actuator's flights through all of the above |
"""

from phm.prognosis.filter import SIRFilter, weighted_quantile
from phm.prognosis.measurement import KDEMeasurementModel
from phm.prognosis.resampling import SCHEMES, multinomial, residual, stratified, systematic
from phm.prognosis.rls import RecursiveLeastSquares
from phm.prognosis.rul import RULPrediction, hazard_cdf, predict_rul
from phm.prognosis.state import RLSDegradationModel
from phm.prognosis.track import TrackResult, track_and_predict

__all__ = [
    "SCHEMES",
    "KDEMeasurementModel",
    "RLSDegradationModel",
    "RULPrediction",
    "RecursiveLeastSquares",
    "SIRFilter",
    "TrackResult",
    "hazard_cdf",
    "multinomial",
    "predict_rul",
    "residual",
    "stratified",
    "systematic",
    "track_and_predict",
    "weighted_quantile",
]
