"""The virtual test bench: the seed's modified production bench (section 3.2) around the EHSA model.

- `rig`: load actuator (force control, finite bandwidth), pressure reducer and tank return, oil temperature
  drift, the by-pass restrictor's digital flowmeter;
- `acquisition`: sample rate, anti-alias filter, ADC quantisation, sensor noise, sensor calibration errors;
- `procedure`: the section-3.2 test procedure (pressurisation with a slow ramp, restrictor setting from the
  flowmeter, back to zero, the repeating on-ground sequence) and the metadata of each run;
- `units`: units under test drawn from the production tolerances or read from TOML, and `truth.json`;
- `campaign`: `generate_campaign(unit, out, ...)`, all runs of one unit in parallel, written atomically;
- `simulator`: the unit under test as the bench sees it, over `workbench.model` and `workbench.simulation`;
- `config`: the bench configuration TOML (`workbench bench generate --config`), engineering units in;
- `make_reference`: regenerates the shipped reference campaign in `bench_data/reference/`.

Only this package (inside `bench_data`) imports `workbench.model`; it does so lazily.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "AcquisitionConfig": "bench_data.virtual_bench.acquisition",
    "SensorSpec": "bench_data.virtual_bench.acquisition",
    "Bench": "bench_data.virtual_bench.rig",
    "ProcedureConfig": "bench_data.virtual_bench.procedure",
    "RunSettings": "bench_data.virtual_bench.procedure",
    "UnitUnderTest": "bench_data.virtual_bench.units",
    "draw_unit": "bench_data.virtual_bench.units",
    "load_unit": "bench_data.virtual_bench.units",
    "resolve_unit": "bench_data.virtual_bench.units",
    "read_truth": "bench_data.virtual_bench.units",
    "CampaignConfig": "bench_data.virtual_bench.campaign",
    "generate_campaign": "bench_data.virtual_bench.campaign",
    "plan_campaign": "bench_data.virtual_bench.campaign",
    "read_manifest": "bench_data.virtual_bench.campaign",
    "load_campaign_config": "bench_data.virtual_bench.config",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'bench_data.virtual_bench' has no attribute {name!r}")
