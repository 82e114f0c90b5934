"""`workbench bench generate`: a campaign of bench runs of one unit under test on the virtual bench.

A thin layer over `workbench.virtual_bench.campaign.generate_campaign`: parses the engineering-unit flags,
shows a progress bar, prints what was written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from bench_data.errors import BadInputError
from workbench.cli.common import JSON_OPTION, emit, stdout


def register(app: typer.Typer) -> None:
    from workbench.cli.bench import bench_app

    bench_app.command("generate")(generate_command)


def parse_list(text: str, flag: str, si_unit: str, default_unit: str) -> list[float]:
    """`"0,1,2,3 L/min"` -> SI values; the unit after the last number applies to all, `default_unit` if none."""
    from bench_data.units import parse_quantity

    body = str(text).strip()
    unit = default_unit
    head, _, tail = body.rpartition(" ")
    if head and not _is_number(tail.split(",")[-1]):
        body, unit = head.strip(), tail
    items = [item.strip() for item in body.split(",")]
    if not body or any(not item for item in items):
        raise BadInputError(flag, f"{text!r} is not a comma-separated list of numbers")
    return [parse_quantity(f"{item} {unit}".strip(), si_unit, flag) for item in items]


def parse_percentages(text: str, flag: str) -> list[float]:
    """`"85,90,95,100"` (percent, an optional trailing %) -> fractions."""
    body = str(text).strip().removesuffix("%").strip()
    try:
        values = [float(item) for item in body.split(",")]
    except ValueError:
        raise BadInputError(flag, f"{text!r} is not a comma-separated list of percentages") from None
    return [v / 100.0 for v in values]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def parse_duration(text: str) -> float:
    """`"30s"`, `"30 s"`, `"0.5 min"` or a bare number of seconds -> s."""
    from bench_data.units import parse_quantity

    raw = str(text).strip()
    for i, ch in enumerate(raw):  # "30s" -> "30 s"
        if ch.isalpha():
            raw = f"{raw[:i].strip()} {raw[i:]}"
            break
    return parse_quantity(raw, "s", "--duration")


def generate_command(
    unit: Annotated[str, typer.Option("--unit", help="Unit under test: a seed (drawn from the production "
                                                      "tolerances) or a parameter TOML file.")],
    out: Annotated[Path, typer.Option("--out", help="Campaign folder to write (must not exist or be empty).")],
    pressures: Annotated[str, typer.Option(help="Supply pressures, % of nominal.")] = "85,90,95,100",
    loads: Annotated[str, typer.Option(help="Load levels, % of the unit's stall load.")] = "0,30,60",
    leakages: Annotated[str, typer.Option(help="Injected leakages (flowmeter reading in the slow ramp); "
                                                "non-zero ones run at --leakage-load.")] = "0,1,2,3 L/min",
    leakage_load: Annotated[float | None, typer.Option(
        help="Load of the injected-leakage runs, % of stall (default: the config's, else 30).")] = None,
    leakage_pressures: Annotated[str | None, typer.Option(
        help="Supply pressures of the injected-leakage runs, % of nominal (default: --pressures).")] = None,
    duration: Annotated[str, typer.Option(help="Length of each run.")] = "30s",
    rate: Annotated[float | None, typer.Option(help="Sample rate, Hz (default: the config's, else 1000).")] = None,
    config_file: Annotated[Path | None, typer.Option("--config", help="Bench configuration TOML (acquisition, "
                                                     "sensors, load actuator, reducer, oil, flowmeter, "
                                                     "procedure); see workbench.virtual_bench.config.")] = None,
    workers: Annotated[int, typer.Option(help="Parallel worker processes.")] = 2,
    seed: Annotated[int, typer.Option(help="Seed of the bench (sensor errors, noise, oil temperature).")] = 0,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing campaign folder.")] = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Generate bench runs of one unit: one Parquet file per run, campaign.json and truth.json."""
    from bench_data.results import check_output
    from workbench.cli.common import ProgressReporter
    from workbench.virtual_bench.campaign import CampaignConfig, check_workers, generate_campaign, plan_for
    from workbench.virtual_bench.config import load_campaign_config
    from workbench.virtual_bench.units import resolve_unit

    config = load_campaign_config(config_file) if config_file is not None else CampaignConfig()
    if rate is not None:
        if not rate > 0:
            raise BadInputError("--rate", f"must be a positive rate in Hz, got {rate:g}")
        config = config.replace(acquisition=config.acquisition.replace(sample_rate=rate))
    if leakage_load is not None:
        config = config.replace(leakage_load=leakage_load / 100.0)
    the_unit = resolve_unit(unit)
    settings = dict(
        pressures=parse_percentages(pressures, "--pressures"), loads=parse_percentages(loads, "--loads"),
        leakages=parse_list(leakages, "--leakages", "m^3/s", "L/min"), duration=parse_duration(duration),
        leakage_pressures=None if leakage_pressures is None else parse_percentages(leakage_pressures,
                                                                                   "--leakage-pressures"),
    )
    total = len(plan_for(config, **settings))  # every flag checked before the progress bar shows
    check_workers(workers)
    check_output(out, overwrite=overwrite)
    with ProgressReporter(f"campaign of {the_unit.serial_number}", total, heartbeat=True) as reporter:
        campaign = generate_campaign(
            the_unit, out, **settings, seed=seed, workers=workers, config=config, overwrite=overwrite,
            progress=lambda done, n, test_id: reporter.update(done, n, f"{test_id} written"),
        )
    result = {"folder": str(campaign.folder), "unit": campaign.unit, "seed": seed, "runs": len(campaign.runs),
              "files": [r.file for r in campaign.runs], "bytes": campaign.size,
              "wall_time_s": round(campaign.wall_time, 3)}
    emit(result, as_json, _render)


def _render(result: dict[str, Any]) -> None:
    stdout.print(f"wrote {result['runs']} runs of {result['unit']['serial_number']} to {result['folder']} "
                 f"({result['bytes'] / 1e6:.2f} MB, {result['wall_time_s']:.1f} s)", highlight=False)
