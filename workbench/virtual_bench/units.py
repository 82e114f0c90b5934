"""Units under test: one EHSA whose true parameters differ from nominal within production tolerances.

A unit is drawn from the parameter table's tolerances with a seed (`draw_unit(7)`), or read from a TOML file in
the parameter table's format (`load_unit("unit.toml")`). Its true values go to `truth.json` next to the runs
(parameter name -> SI value, names exactly as in the parameter table). Only tests read the truth file, to score a
calibration; nothing in `identification` may.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench_data.errors import BadInputError

TRUTH_FILE = "truth.json"


@dataclass(frozen=True, eq=False)
class UnitUnderTest:
    """One unit: its serial number, where it came from, and its true parameters (a `ParameterSet`)."""

    serial_number: str
    params: Any  # workbench.model.ParameterSet
    seed: int | None = None  # the draw's seed, None for a unit read from a file
    source: str = ""  # "drawn from production tolerances, seed 7" or the TOML file

    def describe(self) -> dict[str, Any]:
        return {"serial_number": self.serial_number, "seed": self.seed, "source": self.source}


def _parameter_set_class():
    from workbench.model.parameters import ParameterSet

    return ParameterSet


def serial_for_seed(seed: int) -> str:
    """Serial number of the virtual unit drawn with `seed` (VB = virtual bench)."""
    return f"VB-{seed:06d}"


def draw_unit(seed: int) -> UnitUnderTest:
    """A unit drawn from the production tolerances of the parameter table with `numpy.random.default_rng(seed)`."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise BadInputError("unit", f"a unit seed must be a non-negative whole number, got {seed!r}")
    params = _parameter_set_class().nominal().draw(np.random.default_rng(int(seed)))
    return UnitUnderTest(serial_for_seed(int(seed)), params, int(seed),
                         f"drawn from production tolerances, seed {int(seed)}")


def load_unit(path: str | Path) -> UnitUnderTest:
    """A unit read from a parameter TOML file (the format of `ParameterSet.to_toml`); serial = the file's stem."""
    path = Path(path)
    if path.is_dir():
        raise BadInputError(str(path), "is a directory, not a unit file")
    if not path.is_file():
        raise BadInputError(str(path), "no such unit file")
    params = _parameter_set_class().from_toml(path)
    return UnitUnderTest(path.stem, params, None, str(path))


def resolve_unit(spec: str | int | Path) -> UnitUnderTest:
    """`--unit SEED|unit.toml`: a whole number is a seed, anything else a TOML file."""
    if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
        return draw_unit(int(spec))
    text = str(spec).strip()
    if text.isdigit():
        return draw_unit(int(text))
    if not text.lower().endswith(".toml"):
        raise BadInputError("unit", f"{text!r} is neither a seed (whole number) nor a .toml parameter file")
    return load_unit(text)


def parameter_values(params: Any) -> dict[str, float]:
    """Parameter name -> SI value of a `ParameterSet`, in the table's order."""
    values = params.values
    if isinstance(values, Mapping):
        return {str(k): float(v) for k, v in values.items()}
    return {str(n): float(v) for n, v in zip(params.names, np.asarray(values, dtype=float), strict=True)}


def truth_text(params: Any) -> str:
    """The bytes of `truth.json`: sorted keys, repr-exact floats, so the file is deterministic."""
    return json.dumps(parameter_values(params), indent=2, sort_keys=True) + "\n"


def write_truth(params: Any, folder: str | Path) -> Path:
    """Write `truth.json` (parameter name -> SI value) into `folder`; returns its path."""
    path = Path(folder) / TRUTH_FILE
    path.write_text(truth_text(params), encoding="utf-8")
    return path


def read_truth(path: str | Path) -> dict[str, float]:
    """The true parameters of a generated unit (for tests that score a calibration)."""
    path = Path(path)
    if path.is_dir():
        path = path / TRUTH_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BadInputError(str(path), "no such truth file") from None
    except json.JSONDecodeError as err:
        raise BadInputError(str(path), f"not valid JSON ({err.msg}, line {err.lineno})") from None
    if not isinstance(data, dict) or not all(isinstance(v, (int, float)) for v in data.values()):
        raise BadInputError(str(path), "a truth file maps parameter names to numbers")
    return {str(k): float(v) for k, v in data.items()}
