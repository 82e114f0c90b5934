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

It drives `workbench.model` and `workbench.simulation`; the data it writes lives under `bench_data/`.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "AcquisitionConfig": "workbench.virtual_bench.acquisition",
    "SensorSpec": "workbench.virtual_bench.acquisition",
    "Bench": "workbench.virtual_bench.rig",
    "ProcedureConfig": "workbench.virtual_bench.procedure",
    "RunSettings": "workbench.virtual_bench.procedure",
    "UnitUnderTest": "workbench.virtual_bench.units",
    "draw_unit": "workbench.virtual_bench.units",
    "load_unit": "workbench.virtual_bench.units",
    "resolve_unit": "workbench.virtual_bench.units",
    "read_truth": "workbench.virtual_bench.units",
    "CampaignConfig": "workbench.virtual_bench.campaign",
    "generate_campaign": "workbench.virtual_bench.campaign",
    "plan_campaign": "workbench.virtual_bench.campaign",
    "read_manifest": "workbench.virtual_bench.campaign",
    "load_campaign_config": "workbench.virtual_bench.config",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'workbench.virtual_bench' has no attribute {name!r}")
