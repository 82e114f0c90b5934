"""Checking summary values against `reports/SCHEMAS.md` before anything is rendered.

A report must not render a NaN, a string where a number belongs or an interval whose ends are swapped as if
it were evidence. `check_summary(folder)` walks the summary of a result folder: anywhere, a number must be
finite (JSON has no NaN; `null` means "not available"; the strings `"inf"`/`"-inf"` are allowed only where the
schema allows infinities, the stability margins); and the keys the schema of the folder's kind defines must have
the types it gives, intervals (`ci95_low`/`ci95_high`, `tolerance_low`/`tolerance_high`) ordered low <= high,
file names (`solver_log`, `correlation`, `figures[].file`) inside the folder. The first bad field is a
`BadInputError` naming the folder's summary and the key.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from bench_data.errors import BadInputError
from bench_data.paths import inside
from reports.folders import SUMMARY, Folder

#: Deepest nesting of a summary (lists and objects); SCHEMAS.md needs 5.
MAX_DEPTH = 32

Check = Callable[[Any], str | None]  # None when the value is fine, else what it should be


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def number(v: Any) -> str | None:
    return None if v is None or _is_number(v) else "a number or null"


def margin(v: Any) -> str | None:
    return None if v in ("inf", "-inf") or number(v) is None else "a number, null, \"inf\" or \"-inf\""


def string(v: Any) -> str | None:
    return None if v is None or isinstance(v, str) else "a string"


def boolean(v: Any) -> str | None:
    return None if v is None or isinstance(v, bool) else "true or false"


def integer(v: Any) -> str | None:
    return None if v is None or (isinstance(v, int) and not isinstance(v, bool)) else "a whole number"


def obj(v: Any) -> str | None:
    return None if v is None or isinstance(v, dict) else "an object"


def array(v: Any) -> str | None:
    return None if v is None or isinstance(v, list) else "a list"


def strings(v: Any) -> str | None:
    return None if v is None or (isinstance(v, list) and all(isinstance(x, str) for x in v)) else \
        "a list of strings"


Schema = dict[str, "Check | Schema | list"]  # a key -> a check, a nested object schema, or [item schema]

_INTERVALS = (("ci95_low", "ci95_high"), ("tolerance_low", "tolerance_high"), ("bound_low", "bound_high"),
              ("leak_coefficient_ci95_low", "leak_coefficient_ci95_high"))
_MARGINS: Schema = {k: margin for k in ("gain_db", "phase_deg", "gain_crossover_rad_s", "phase_crossover_rad_s",
                                        "bandwidth_rad_s")}
_LINEAR_POINT: Schema = {"value": number, "Kq": number, "Kc": number, "Kp": number, "omega_h": number,
                         "zeta_h": number, "margins": _MARGINS}
_COMMON: Schema = {
    "figures": [{"file": string, "caption": string}],
    "warnings": strings,
    "excluded": [{"run": string, "reason": string}],
    "unit": {"part_number": string, "serial_number": string},
    "method": obj,
}
SCHEMAS: dict[str, Schema] = {
    "bench-inspect": {
        "valid": boolean,
        "runs": [{"file": string, "format": string, "samples": integer, "sample_rate": number, "duration": number,
                  "channels": [{"name": string, "unit": string, "minimum": number, "maximum": number,
                                "description": string}],
                  "metadata": obj, "problems": strings, "valid": boolean}],
    },
    "fit": {
        "parameters": [{"name": string, "unit": string, "nominal": number, "tolerance_low": number,
                        "tolerance_high": number, "bound_low": number, "bound_high": number, "estimate": number,
                        "ci95_low": number, "ci95_high": number, "std": number, "prior_std": number,
                        "std_ratio": number, "data_share": number, "determination": string,
                        "determination_reason": string, "at_bound": boolean, "used_value": number}],
        "validation": [{"run": string, "fit": obj}],
        "runs": [{"id": string, "role": string, "reason": string, "supply_fraction": number,
                  "load_fraction": number, "leakage_setting": number}],
        "correlation": string,
        "solver": {"name": string, "status": string, "converged": boolean, "iterations": integer, "cost": number,
                   "warnings": strings},
        "solver_log": string,
        "identifiability": obj,
        "noise_model": obj,
        "leakage": [{"run": string, "estimated_flow_270bar": number, "flowmeter": number,
                     "leak_coefficient": number, "internal_flow_270bar": number,
                     "leak_coefficient_ci95_low": number, "leak_coefficient_ci95_high": number, "source": string,
                     "held_out": boolean}],
    },
    "linearize": {
        "Kq": number, "Kc": number, "Kp": number, "omega_h": number, "zeta_h": number, "margins": _MARGINS,
        "operating_point": {"supply_pressure": number, "load_fraction": number, "rod_position": number,
                            "leakage": number, "oil_temperature": number},
        "poles": [{"re": number, "im": number}],
        "sweep_variable": string, "sweep_unit": string,
        "sweep": [_LINEAR_POINT],
    },
    # PHM and DOE folders (phm/README.md, workbench/doe/run.py): the keys their sections and requirements read.
    "phm-fleet": {
        "actuators": integer, "flight_hours_per_actuator": number, "eol_leak_lpm_270bar": number,
        "t_eol_fh": array, "flown_fh": array, "archard_coefficients": array, "archard_mean": number,
        "accelerated_wear_factor": number,
        "features": strings, "fault_levels": obj, "fault_units": obj, "windows": obj, "flights": integer,
        "rows": integer,
    },
    "phm-diagnosis": {
        "false_alarms": integer, "healthy_flights": integer, "missed_detections": integer,
        "wear_actuators": integer,
        "mean_leakage_at_detection_lpm_270bar": number, "classification_rate_onset": number,
        "classification_rate_mild": number, "solver": string, "solver_status": string, "config": obj,
        "false_alarm_actuators": array,
        "detections": [{"actuator": integer, "t_detect_fh": number, "leak_lpm_270bar_at_detection": number,
                        "predicted_mode": string, "detect_features": strings}],
    },
    "phm-prognosis": {
        "mean_RA": number, "mean_CRA": number, "mean_PH_FH": number, "alpha": number, "beta": number,
        "lam": number,
        "alpha_lambda_pass_rate": number, "actuators_scored": integer, "eol_leak_lpm_270bar": number,
        "hazard_zone_lpm_270bar": array, "seed_reference": obj,
        "actuators": [{"actuator": integer, "t_eol_fh": number, "t_detect_fh": number, "RA": number, "CRA": number,
                       "PH_FH": number, "alpha_lambda": boolean, "predictions": integer, "prognosed": boolean,
                       "reason": string}],
    },
    "doe": {"name": string, "design": string, "points": integer, "done": integer, "failed": integer,
            "factors": strings, "responses": obj},
}
#: Keys whose string value names a file of the folder.
FILE_KEYS = ("solver_log", "correlation")


def _fail(folder: Folder, key: str, what: str) -> BadInputError:
    return BadInputError(folder.path / SUMMARY, f"key '{key}' {what}")


def _finite(folder: Folder, value: Any, key: str, depth: int = 0, infinities: bool = False) -> None:
    """Every number under `value` finite; nesting bounded."""
    if depth > MAX_DEPTH:
        raise _fail(folder, key, f"is nested deeper than {MAX_DEPTH} levels")
    if isinstance(value, float) and not math.isfinite(value):
        raise _fail(folder, key, f"is {value!r}, not a finite number (write null for 'not available')")
    if isinstance(value, dict):
        for k, v in value.items():
            _finite(folder, v, f"{key}.{k}" if key else str(k), depth + 1)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _finite(folder, v, f"{key}[{i}]", depth + 1)


def _describe(value: Any) -> str:
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 40 else text[:37] + '...'}"


def _apply(folder: Folder, schema: Schema, node: dict[str, Any], prefix: str) -> None:
    for key, rule in schema.items():
        if key not in node:
            continue
        value, where = node[key], f"{prefix}{key}"
        if isinstance(rule, dict):
            if value is None:
                continue
            if not isinstance(value, dict):
                raise _fail(folder, where, f"must be an object, found {_describe(value)}")
            _apply(folder, rule, value, f"{where}.")
        elif isinstance(rule, list):
            if value is None:
                continue
            if not isinstance(value, list):
                raise _fail(folder, where, f"must be a list, found {_describe(value)}")
            for i, item in enumerate(value):
                if not isinstance(item, dict):
                    raise _fail(folder, f"{where}[{i}]", f"must be an object, found {_describe(item)}")
                _apply(folder, rule[0], item, f"{where}[{i}].")
        else:
            expected = rule(value)
            if expected is not None:
                raise _fail(folder, where, f"must be {expected}, found {_describe(value)}")
    for low, high in _INTERVALS:
        lo, hi = node.get(low), node.get(high)
        if _is_number(lo) and _is_number(hi) and lo > hi:
            raise _fail(folder, f"{prefix}{low}", f"{lo:g} is above {high} {hi:g} (an interval needs low <= high)")


def check_summary(folder: Folder) -> None:
    """Check `folder.summary` against the schema of its kind (module docstring); `BadInputError` if bad."""
    summary = folder.summary
    _finite(folder, summary, "")
    _apply(folder, {**_COMMON, **SCHEMAS.get(folder.kind, {})}, summary, "")
    for key in FILE_KEYS:
        if isinstance(summary.get(key), str):
            inside(folder.path, summary[key], key=f"{SUMMARY}: {key}")
    for i, fig in enumerate(summary.get("figures") or []):
        if isinstance(fig.get("file"), str):
            inside(folder.path, fig["file"] + ".svg", key=f"{SUMMARY}: figures[{i}].file")
