"""Settings of a fit (`workbench fit --config fit.toml`), checked with pydantic (unknown keys are errors).

    # fit.toml
    params = ["bulk_modulus_ref", "h_leak"]   # default: the documented default set (identification.defaults)
    holdout = ["s095_l30_q0p00"]
    map_prior = false          # tolerances as a Gaussian prior (MAP) instead of plain least squares
    nuisance = "shared"        # sensor offsets (and the rod LVDT gain) shared by all runs; "per-run"; "none"
    rate_hz = 100.0            # outputs compared as block means at about this rate
    start_s = "auto"           # window start: "auto" = the hold at zero before the test sequence, or seconds
    windows_s = [2.5]          # windows fitted in turn (short first, e.g. [2.0, 5.0]); the last gives the estimate
    rtol = 1e-7                # accurate integrator (IDAS)
    threads = 1
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from bench_data.errors import BadInputError


class FitConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    params: list[str] | None = None
    holdout: list[str] = Field(default_factory=list)
    map_prior: bool = False
    nuisance: Literal["shared", "per-run", "none"] = "shared"
    rate_hz: float | None = Field(100.0, gt=0)
    start_s: float | Literal["auto"] = "auto"
    duration_s: float | None = Field(None, gt=0)
    windows_s: list[float | None] = Field(default_factory=lambda: [2.5])
    rtol: float = Field(1e-7, gt=0, lt=1e-2)
    threads: int = Field(1, ge=1, le=64)
    box: float = Field(4.0, gt=0)
    sigma_ratio: float = Field(0.5, gt=0)
    rel_ci: float = Field(0.02, gt=0)
    max_iter: int = Field(40, ge=1)
    substeps: int = Field(4, ge=1, le=64)

    def calibrator_kwargs(self) -> dict:
        return {
            "params": self.params, "holdout": self.holdout, "map_prior": self.map_prior,
            "nuisance": self.nuisance, "rate": self.rate_hz, "start": self.start_s, "duration": self.duration_s,
            "windows": tuple(self.windows_s), "rtol": self.rtol, "threads": self.threads, "box": self.box,
            "sigma_ratio": self.sigma_ratio, "rel_ci": self.rel_ci, "max_iter": self.max_iter,
            "substeps": self.substeps,
        }


def load_fit_config(path: str | Path | None) -> FitConfig:
    """The settings in `path` (TOML), or the defaults; a bad file or key -> BadInputError naming it."""
    if path is None:
        return FitConfig()
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BadInputError(str(path), "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise BadInputError(str(path), f"not valid TOML ({exc})") from None
    try:
        return FitConfig(**data.get("fit", data))
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(x) for x in err["loc"]) or "fit"
        raise BadInputError(f"{path}: {key}", err["msg"]) from None
