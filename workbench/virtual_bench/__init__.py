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

from workbench.virtual_bench.acquisition import AcquisitionConfig, SensorSpec
from workbench.virtual_bench.campaign import CampaignConfig, generate_campaign, plan_campaign, read_manifest
from workbench.virtual_bench.config import load_campaign_config
from workbench.virtual_bench.procedure import ProcedureConfig, RunSettings
from workbench.virtual_bench.rig import Bench
from workbench.virtual_bench.units import UnitUnderTest, draw_unit, load_unit, read_truth, resolve_unit

__all__ = [
    "AcquisitionConfig", "Bench", "CampaignConfig", "ProcedureConfig", "RunSettings", "SensorSpec",
    "UnitUnderTest", "draw_unit", "generate_campaign", "load_campaign_config", "load_unit", "plan_campaign",
    "read_manifest", "read_truth", "resolve_unit",
]
