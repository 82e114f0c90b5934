"""`workbench bench ...`: look at bench files and convert them.

`bench_app` is a module-level typer sub-app so other modules can add commands to it (`@bench_app.command()`).
Every command is a thin layer over `bench_data` (heavy imports inside the functions keep `workbench --help` fast).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.text import Text

from bench_data.errors import BadInputError
from workbench.cli.common import JSON_OPTION, OverwriteOption, emit, info, stderr, stdout

bench_app = typer.Typer(
    name="bench", help="Bench files: channels (what a raw file holds), inspect (check runs), convert (to another "
                       "format), generate (a unit's campaign on the virtual bench).", no_args_is_help=True,
    add_completion=False, pretty_exceptions_enable=False,
)

ChannelMapOption = Annotated[
    Path | None,
    typer.Option("--channel-map", metavar="MAP.toml", help="TOML mapping the rig's channel names and units onto "
                 "the vocabulary (`workbench bench channels FILE` prints a starter map); default: the file's "
                 "sidecar RUN.toml, if any."),
]
ResampleOption = Annotated[
    float | None,
    typer.Option("--resample", help="Interpolate all channels onto one time base at this rate, Hz (for "
                 "multi-rate files).", metavar="HZ"),
]


def register(app: typer.Typer) -> None:
    app.add_typer(bench_app, name="bench")


def _load_map(channel_map: Path | None):
    if channel_map is None:
        return None
    from bench_data.channel_map import load_channel_map

    return load_channel_map(channel_map)


@bench_app.command("inspect")
def inspect_command(
    files: Annotated[list[Path], typer.Argument(metavar="FILE_OR_FOLDER...", help="Bench files, or folders of "
                                                "them (searched --depth levels down; sidecars are skipped).")],
    channel_map: ChannelMapOption = None,
    resample: ResampleOption = None,
    depth: Annotated[int, typer.Option("--depth", metavar="LEVELS", help="How deep a folder is searched "
                                       "(1: its own files only).")] = 3,
    out: Annotated[
        Path | None, typer.Option("--out", metavar="DIR",
                                  help="Also write a bench-inspect result folder here (for reports).")
    ] = None,
    overwrite: OverwriteOption = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Show each run's channels, units, rate, duration, min/max, metadata and validation verdict.

    Exit code 2 (with one error line per bad file) when any file is unreadable or invalid.
    """
    from bench_data.inspection import expand

    cmap = _load_map(channel_map)
    paths, skipped = expand(files, depth=depth)
    for item in skipped:
        info(f"skipped {item.path}: {item.reason}")
    if not paths:
        raise BadInputError(" ".join(map(str, files)), f"no bench files to inspect (searched {depth} level(s) "
                                                       "down; --depth searches deeper)")
    from bench_data.inspection import inspect_files, inspect_to_folder

    if out is None:
        reports = inspect_files(paths, channel_map=cmap, resample=resample)
    else:
        reports = inspect_to_folder(paths, out, channel_map=cmap, resample=resample, overwrite=overwrite)
        if all(r.valid for r in reports):
            info(f"wrote {out}")
    for warning in (w for r in reports if r.valid for w in r.warnings):  # a bad file gets its one error line
        stderr.print(Text.assemble(("warning: ", "yellow"), warning), highlight=False)
    emit([r.to_dict() for r in reports], as_json, lambda _: [_render(r) for r in reports])
    bad = [r for r in reports if not r.valid]
    for report in bad:
        stderr.print(Text.assemble(("error: ", "red"), report.problems[0]), highlight=False)
    if bad:
        raise typer.Exit(2)


@bench_app.command("channels")
def channels_command(
    file: Annotated[Path, typer.Argument(metavar="FILE", help="A raw bench file (CSV, Parquet, MAT, HDF5, TDMS, "
                                         "MDF4) with the rig's own channel names.")],
    map_out: Annotated[Path | None, typer.Option("--map-out", metavar="MAP.toml", help="Also write the starter "
                                                 "channel map to this file (not replaced unless --overwrite).")]
    = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace an existing --map-out file.")] = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """List a raw file's stored channels (group, name, unit, samples, rate, guessed vocabulary name) and print a
    starter channel map to edit; nothing is converted or validated."""
    from bench_data.listing import list_channels

    if map_out is not None:
        from bench_data.results import check_output_file

        check_output_file(map_out, [file], overwrite=overwrite)
    listing = list_channels(file)
    if map_out is not None:
        from bench_data.atomic import atomic_path

        map_out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(map_out) as tmp:
            Path(tmp).write_text(listing.starter_map(), encoding="utf-8")
        info(f"wrote the starter channel map {map_out}")
    emit(listing.to_dict(), as_json, lambda _: _render_channels(listing))


def _render_channels(listing: Any) -> None:
    from rich.markup import escape
    from rich.table import Table

    side = f"; sidecar map {listing.sidecar} applies when it is read" if listing.sidecar else ""
    table = Table(title=f"{escape(listing.file)}  ({listing.format}, {len(listing.channels)} channels{side})",
                  title_justify="left", show_edge=False)
    for column in ("stored as", "unit", "samples", "rate", "type", "probably"):
        table.add_column(column, justify="right" if column in ("samples", "rate") else "left")
    for ch in listing.channels:
        rate = f"{ch.rate:.6g} Hz" if math.isfinite(ch.rate) else "?"
        table.add_row(escape(ch.key), escape(ch.unit or "(none)"), str(ch.samples), rate, ch.dtype,
                      ch.guess or "?")
    stdout.print(table)
    if listing.attributes:
        attrs = "; ".join(f"{k} {v}" for k, v in list(listing.attributes.items())[:12])
        stdout.print(Text(f"file attributes: {attrs}"), highlight=False)
    stdout.print()
    stdout.print("starter channel map (check every line; --map-out FILE writes it):", highlight=False)
    stdout.print(listing.starter_map(), highlight=False, markup=False)


def _render(report: Any) -> None:
    from rich.markup import escape
    from rich.table import Table

    if not report.channels:
        stdout.print(Text.assemble((report.file, "bold"), "  ", ("unreadable", "red"), f": {report.problems[0]}"))
        stdout.print()
        return
    rate = f"{report.sample_rate:.6g} Hz" if math.isfinite(report.sample_rate) else "? Hz"
    title = f"{escape(report.file)}  ({report.format}, {report.samples} samples, {rate}, {report.duration:.6g} s)"
    table = Table(title=title, title_justify="left", show_edge=False)
    for column, justify in (("channel", "left"), ("unit", "left"), ("min", "right"), ("max", "right")):
        table.add_column(column, justify=justify)  # type: ignore[arg-type]
    for ch in report.channels:
        table.add_row(ch.name, ch.unit, f"{ch.minimum:.6g}", f"{ch.maximum:.6g}")
    stdout.print(table)
    if report.channel_map:
        stdout.print(Text(f"channel map: {report.channel_map}"), highlight=False)
    stdout.print(Text(_metadata_line(report.metadata)), highlight=False)
    if report.valid:
        stdout.print("verdict: [green]valid[/green]")
    else:
        more = f" (+{len(report.problems) - 1} more)" if len(report.problems) > 1 else ""
        verdict = Text.assemble("verdict: ", ("invalid", "red"), f": {report.problems[0]}{more}")
        stdout.print(verdict, highlight=False)
    stdout.print()


def _metadata_line(meta: dict[str, Any]) -> str:
    """The metadata in engineering units, empty fields left out."""
    from bench_data.units import from_si

    def number(key: str, unit: str, fmt: str = ".4g") -> str | None:
        value = meta.get(key)
        return None if value is None else f"{float(from_si(value, unit)):{fmt}} {unit}"

    parts = {
        "part": meta["part_number"], "serial": meta["serial_number"], "test": meta["test_id"],
        "date": meta["date"],
        "supply": f"{100 * meta['supply_fraction']:.4g} % of {number('nominal_supply_pressure', 'bar')}",
        "load": f"{100 * meta['load_fraction']:.4g} % of stall",
        # the bench's by-pass restrictor target (the flowmeter in the slow ramp), not a leakage at 270 bar
        "by-pass leakage setting": (f"{number('leakage_setting', 'L/min')} (restrictor target in the slow ramp)"
                                    if meta.get("leakage_setting") else None),
        "oil": number("oil_temperature", "degC"),
        "stimulus": meta["stimulus"],
        "source": f"{meta['source_file']} (sha256 {meta['source_sha256'][:12]})" if meta["source_file"] else "",
        "resampled": "yes" if meta["resampled"] else "",
    }
    parts.update({f"extra.{k}": str(v) for k, v in meta["extra"].items()})
    return "metadata: " + "; ".join(f"{k} {v}" for k, v in parts.items() if v)


@bench_app.command("convert")
def convert_command(
    source: Annotated[Path, typer.Argument(metavar="SOURCE", help="The bench file to read (any supported "
                                           "format).")],
    target: Annotated[Path, typer.Argument(metavar="TARGET", help="The file to write: .parquet, .csv, .mat (or "
                                           ".h5, .tdms, .mf4).")],
    channel_map: ChannelMapOption = None,
    resample: ResampleOption = None,
    units: Annotated[str, typer.Option(metavar="si|eng", help="si (exact) or eng (bar, mm, mA, degC) in the "
                                       "written file.")] = "si",
    mat_version: Annotated[str, typer.Option(metavar="5|7.3", help="MAT file version: 5 or 7.3.")] = "5",
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace an existing TARGET file.")] = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Read, validate and write a run in another format (atomically: nothing is written on any error)."""
    from bench_data.io import applied_channel_map, file_format, read_run, write_run
    from bench_data.results import check_output_file

    file_format(target)  # an unknown target type fails before any reading
    if units not in ("si", "eng"):
        raise BadInputError("--units", f"must be si or eng, got {units!r}")
    if mat_version not in ("5", "7.3"):
        raise BadInputError("--mat-version", f"must be 5 or 7.3, got {mat_version!r}")
    check_output_file(target, [source], overwrite=overwrite)
    applied = applied_channel_map(source, channel_map)
    run = read_run(source, channel_map=_load_map(channel_map), resample=resample)
    if applied:
        info(f"channel map: {applied}")
    for warning in run.warnings:
        stderr.print(Text.assemble(("warning: ", "yellow"), warning), highlight=False)
    target.parent.mkdir(parents=True, exist_ok=True)
    write_run(run, target, units=units, mat_version=mat_version)
    result = {"input": str(source), "output": str(target), "channels": run.names, "samples": len(run),
              "sample_rate_hz": run.sample_rate, "resampled": run.metadata.resampled, "channel_map": applied,
              "warnings": list(run.warnings)}
    emit(result, as_json, _render_convert)


def _render_convert(result: dict[str, Any]) -> None:
    info(f"wrote {result['output']} ({len(result['channels'])} channels, {result['samples']} samples)")
