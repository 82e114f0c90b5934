"""Failure prognosis (seed section 5.2): SIR particle filter, RLS-tuned state model, KDE measurement model, RUL."""

from phm.prognosis.filter import SIRFilter, weighted_quantile
from phm.prognosis.resampling import multinomial, residual, stratified, systematic

__all__ = ["SIRFilter", "multinomial", "residual", "stratified", "systematic", "weighted_quantile"]
