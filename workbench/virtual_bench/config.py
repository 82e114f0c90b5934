"""The virtual bench's configuration file (TOML, `workbench bench generate --config FILE`).

Every key is optional and overrides the documented default of the same name in `acquisition.py`, `rig.py` and
`procedure.py`; unknown keys are an error. Quantities are written with their unit (a bare number is SI)::

    leakage_load = 0.3                   # of stall
    method = "cvodes"                    # workbench.simulation method

    [acquisition]
    sample_rate = "500 Hz"
    oversampling = 2
    anti_alias_order = 4
    anti_alias_cutoff = 0.25             # of the sample rate
    channels = ["time", "position_command", "rod_position", "rod_lvdt_v1", "rod_lvdt_v2"]

    [acquisition.sensors.p1]             # low, high, noise, gain_error, offset_error, bits
    noise = "0.3 bar"

    [bench.load_actuator]                # bandwidth, velocity_feedthrough, position_loop_bandwidth
    bandwidth = "15 Hz"
    [bench.reducer]                      # nominal_supply, tank_pressure, pressurisation_time, ...
    setting_error = "1 bar"
    [bench.oil]                          # start_mean, start_spread, drift_low, drift_high
    start_mean = "35 degC"
    [bench.flowmeter]                    # time_constant, update_rate, resolution, noise, accuracy_*
    time_constant = "1.5 s"

    [procedure]                          # slow_ramp_amplitude, steady_time, settle_time, return_time, ...
    steady_time = "4 s"

    [[procedure.sequence]]               # optional: the test sequence after the lead-in (default: the seed's
    type = "sine"                        # bench-sequence block), repeated to the end of the run; the keys of a
    amplitude_mm = 2.0                   # scenario file's [[segment]] (workbench.simulation.scenarios) but the
    frequency_hz = 5.0                   # supply and load, which the reducer and load actuator set per run
    duration_s = 2.0
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bench_data.channels import CHANNELS
from bench_data.errors import BadInputError
from bench_data.tomlfile import read_toml
from workbench.virtual_bench.campaign import CampaignConfig

#: SI unit of each dimensional field (the others are plain numbers). Sensor fields take their channel's unit.
FIELD_UNITS: dict[str, str] = {
    "acquisition.sample_rate": "Hz",
    "bench.load_actuator.bandwidth": "Hz",
    "bench.load_actuator.velocity_feedthrough": "N*s/m",
    "bench.load_actuator.position_loop_bandwidth": "Hz",
    "bench.reducer.nominal_supply": "Pa",
    "bench.reducer.tank_pressure": "Pa",
    "bench.reducer.pressurisation_time": "s",
    "bench.reducer.setting_error": "Pa",
    "bench.reducer.droop": "Pa*s/m^3",
    "bench.reducer.time_constant": "s",
    "bench.oil.start_mean": "K",
    "bench.oil.start_spread": "delta_degC",  # a temperature difference: "3 K" or "3 delta_degC"
    "bench.oil.drift_low": "K/s",
    "bench.oil.drift_high": "K/s",
    "bench.flowmeter.time_constant": "s",
    "bench.flowmeter.update_rate": "Hz",
    "bench.flowmeter.resolution": "m^3/s",
    "bench.flowmeter.noise": "m^3/s",
    "bench.flowmeter.accuracy_floor": "m^3/s",
    "procedure.steady_time": "s",
    "procedure.settle_time": "s",
    "procedure.return_time": "s",
    "procedure.hold_time": "s",
}
_SENSOR_UNIT_FIELDS = ("low", "high", "noise", "offset_error")
_BENCH_PARTS = ("load_actuator", "reducer", "oil", "flowmeter")


def load_campaign_config(path: str | Path, base: CampaignConfig | None = None) -> CampaignConfig:
    """The configuration in a TOML file, over `base` (the defaults). Bad content -> `BadInputError`."""
    path = Path(path)
    data = read_toml(path, what="configuration")
    return config_from_dict(data, str(path), base or CampaignConfig())


def config_from_dict(data: Mapping[str, Any], where: str, base: CampaignConfig) -> CampaignConfig:
    _known(data, ("acquisition", "bench", "procedure", "leakage_load", "method"), "", where)
    acquisition = _section(data, "acquisition", where)
    sensors = dict(base.acquisition.sensors)
    for name, table in _section(acquisition, "sensors", where, "acquisition.").items():
        if name not in sensors:
            raise BadInputError(f"{where}: acquisition.sensors.{name}", "no analog sensor has this channel name")
        sensors[name] = _apply(sensors[name], _table(table, f"acquisition.sensors.{name}", where),
                               f"acquisition.sensors.{name}", where, units=_sensor_units(name))
    channels = acquisition.get("channels")
    if channels is not None:
        _check_channels(channels, where)
    top = {k: v for k, v in acquisition.items() if k not in ("sensors", "channels")}
    acq = _apply(base.acquisition, top, "acquisition", where)
    acq = dataclasses.replace(acq, sensors=sensors, **({"channels": tuple(channels)} if channels else {}))
    bench_table = _section(data, "bench", where)
    _known(bench_table, _BENCH_PARTS, "bench.", where)
    bench = dataclasses.replace(base.bench, **{
        part: _apply(getattr(base.bench, part), _section(bench_table, part, where, "bench."), f"bench.{part}",
                     where)
        for part in _BENCH_PARTS
    })
    procedure_table = dict(_section(data, "procedure", where))
    sequence = procedure_table.pop("sequence", None)
    procedure = _apply(base.procedure, procedure_table, "procedure", where)
    if sequence is not None:
        procedure = dataclasses.replace(procedure, sequence=_sequence(sequence, where))
    changes: dict[str, Any] = {"acquisition": acq, "bench": bench, "procedure": procedure}
    if "leakage_load" in data:
        changes["leakage_load"] = _number(data["leakage_load"], f"{where}: leakage_load")
    if "method" in data:
        if not isinstance(data["method"], str):
            raise BadInputError(f"{where}: method", "must be the name of a simulation method")
        changes["method"] = data["method"]
    return dataclasses.replace(base, **changes)


def _sequence(value: Any, where: str) -> tuple:
    """`[[procedure.sequence]]` tables -> `Segment`s (SI), validated as a scenario file's segments."""
    from pydantic import ValidationError

    from bench_data.tomlfile import validation_message
    from workbench.simulation.scenarios import Segment, SegmentSpec

    if not isinstance(value, list) or not value:
        raise BadInputError(f"{where}: procedure.sequence", "must be a non-empty list of segment tables")
    out = []
    for k, table in enumerate(value, start=1):
        here = f"{where}: procedure.sequence[{k}]"
        table = _table(table, f"procedure.sequence[{k}]", where)
        for key in ("supply_pressure_bar", "load_force_kN"):
            if key in table:
                raise BadInputError(here, f"{key} is set per run by the bench (the campaign's pressures and "
                                          "loads), not in the sequence")
        try:
            spec = SegmentSpec.model_validate(table)
        except ValidationError as err:
            raise BadInputError(here, validation_message(err)) from None
        out.append(Segment(spec.type, spec.duration_s, amplitude=spec.amplitude_mm * 1e-3,
                           frequency=spec.frequency_hz, rise_time=spec.rise_time_s))
    return tuple(out)


def _sensor_units(channel: str) -> dict[str, str]:
    unit = CHANNELS[channel].si_unit
    return {f"acquisition.sensors.{channel}.{name}": unit for name in _SENSOR_UNIT_FIELDS}


def _section(data: Mapping[str, Any], key: str, where: str, prefix: str = "") -> Mapping[str, Any]:
    return _table(data.get(key, {}), prefix + key, where)


def _table(value: Any, key: str, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise BadInputError(f"{where}: {key}", "must be a table")
    return value


def _known(data: Mapping[str, Any], keys: tuple[str, ...], prefix: str, where: str) -> None:
    for key in data:
        if key not in keys:
            raise BadInputError(f"{where}: {prefix}{key}", f"unknown key (known: {', '.join(keys)})")


def _apply(obj: Any, table: Mapping[str, Any], prefix: str, where: str,
           units: Mapping[str, str] | None = None) -> Any:
    """`obj` (a frozen dataclass) with the table's values, each converted to the field's SI unit."""
    fields = {f.name: f for f in dataclasses.fields(obj) if f.name not in ("sensors", "channels")}
    _known(table, tuple(fields), prefix + ".", where)
    units = {**FIELD_UNITS, **(units or {})}
    changes = {}
    for key, value in table.items():
        here = f"{where}: {prefix}.{key}"
        unit = units.get(f"{prefix}.{key}")
        if unit is not None:
            changes[key] = _quantity(value, unit, here)
        elif isinstance(getattr(obj, key), int) and not isinstance(getattr(obj, key), bool):
            if isinstance(value, bool) or not isinstance(value, int):
                raise BadInputError(here, f"must be a whole number, got {value!r}")
            changes[key] = value
        else:
            changes[key] = _number(value, here)
    return dataclasses.replace(obj, **changes)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise BadInputError(where, f"must be a number, got {value!r}")
    return float(value)


def _quantity(value: Any, si_unit: str, where: str) -> float:
    """A number (SI) or a string "<number> <unit>" converted to `si_unit`; a wrong dimension is an error."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, str):
        raise BadInputError(where, f"must be a number or a quantity with its unit, got {value!r}")
    import pint

    from bench_data.units import registry

    reg = registry()
    try:
        quantity = reg.Quantity(value.strip())
        target = reg.Unit(si_unit.replace("^", "**"))
        return float(quantity.to(target).magnitude)
    except pint.errors.DimensionalityError:
        raise BadInputError(where, f"{value!r} is not a quantity in {si_unit}") from None
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError, AttributeError, TypeError,
            ValueError, AssertionError, SyntaxError):
        raise BadInputError(where, f"{value!r} is not a number with a unit") from None


def _check_channels(channels: Any, where: str) -> None:
    if not isinstance(channels, list) or not all(isinstance(c, str) for c in channels):
        raise BadInputError(f"{where}: acquisition.channels", "must be a list of channel names")
    for name in channels:
        if name not in CHANNELS:
            raise BadInputError(f"{where}: acquisition.channels", f"{name!r} is not a channel of the vocabulary")
    if "time" not in channels:
        raise BadInputError(f"{where}: acquisition.channels", "must include 'time'")
