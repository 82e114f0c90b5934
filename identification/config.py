"""The fit config file (`workbench fit --config fit.toml`): the `Calibrator`'s hyper-parameters under their own
names, the grouped ones as tables. The schema is generated from `Calibrator.__init__` (and the `WindowSpec` and
`IntegratorOptions` fields), so there is no second list of settings; unknown keys are errors.

    # fit.toml
    params = ["bulk_modulus_ref", "h_leak"]   # default: the model's documented set (docs/IDENTIFIABILITY.md)
    holdout = ["s095_l30_q0p00"]
    map_prior = false          # tolerances as a Gaussian prior (MAP) instead of plain least squares
    nuisance = "shared"        # sensor offsets (and the rod LVDT gain) shared by all runs; "per-run"; "none"
    threads = 1

    [window]
    lengths_s = [2.5]          # windows fitted in turn (short first, e.g. [2.0, 5.0]); the last gives the estimate
    start_s = "auto"           # "auto" = the hold at zero before the test sequence, or seconds
    rate_hz = 100.0            # outputs compared as block means at about this rate

    [integrator]
    rtol = 1e-7                # accurate integrator (IDAS)
    atol = 1e-8

The whole file may also sit under a `[fit]` table. Types are checked when the file is read (pydantic); values
(ranges, choices) by the same checks `Calibrator.fit` makes, so a bad value is reported with the file's name
before any run is read.
"""

from __future__ import annotations

import inspect
import typing
from functools import cache
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError, create_model

from bench_data.errors import BadInputError
from bench_data.tomlfile import read_toml, validation_message
from identification.calibrator import NOT_SETTINGS, Calibrator, WindowSpec
from identification.simulator import IntegratorOptions

_STRICT = ConfigDict(extra="forbid")


def _dataclass_model(cls: type) -> type[BaseModel]:
    hints = typing.get_type_hints(cls)
    fields = {f: (hints[f], getattr(cls(), f)) for f in cls.__dataclass_fields__}
    return create_model(f"{cls.__name__}Table", __config__=_STRICT, **fields)


#: hyper-parameters given as a table of a dataclass's fields
_GROUPS = {"window": WindowSpec, "integrator": IntegratorOptions}


@cache
def fit_config_model() -> type[BaseModel]:
    """The pydantic model of a fit config file, from `Calibrator.__init__`'s keyword arguments."""
    hints = typing.get_type_hints(Calibrator.__init__)
    fields: dict[str, Any] = {}
    for name, par in inspect.signature(Calibrator.__init__).parameters.items():
        if par.kind is not inspect.Parameter.KEYWORD_ONLY or name in NOT_SETTINGS:
            continue
        if name in _GROUPS:
            fields[name] = (_dataclass_model(_GROUPS[name]) | None, None)
        else:
            fields[name] = (hints[name], par.default)
    return create_model("FitConfig", __config__=_STRICT, **fields)


def calibrator_kwargs(data: dict[str, Any], where: str = "fit config") -> dict[str, Any]:
    """Keyword arguments of `Calibrator` from a parsed fit config (a dict as from TOML); a bad key, type or
    value -> `BadInputError` naming `where` and the key."""
    try:
        parsed = fit_config_model()(**data)
    except ValidationError as exc:
        raise BadInputError(where, validation_message(exc)) from None
    kwargs: dict[str, Any] = {}
    for name in parsed.model_fields_set:
        value = getattr(parsed, name)
        if name in _GROUPS:
            value = _GROUPS[name](**{k: getattr(value, k) for k in value.model_fields_set}) if value else None
            if value is None:
                continue
        kwargs[name] = value
    try:
        Calibrator(**kwargs)._check_hyperparameters()
    except BadInputError as exc:
        raise BadInputError(where, f"key {exc.where}: {exc.what}") from None
    return kwargs


def load_fit_config(path: str | Path | None) -> dict[str, Any]:
    """`Calibrator` keyword arguments from the fit config file `path` (TOML), {} for None; a bad file, key or
    value -> `BadInputError` naming the file and the key."""
    if path is None:
        return {}
    data = read_toml(path, what="fit config")
    return calibrator_kwargs(data.get("fit", data), str(path))
