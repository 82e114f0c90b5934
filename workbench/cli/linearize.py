"""`workbench linearize`: trim the EHSA model at an operating point, linearise it and analyse the servo loop.

A thin layer over `workbench.linear`: `--at` and `--sweep` are parsed (and the parameter file read) before any
model is built, so bad input costs nothing and writes nothing.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from workbench.cli.common import JSON_OPTION, OverwriteOption, emit, info, stdout

DEFAULT_AT = "ps=345 bar, load=30 %, x=0 mm, T=40 degC"


def register(app: typer.Typer) -> None:
    app.command("linearize")(linearize_command)


def linearize_command(
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Result folder to write.")],
    at: Annotated[str, typer.Option("--at", metavar="KEY=VALUE,...", help="Operating point: ps, pr (absolute "
                                    "pressures), load (% of stall or N), x (rod position), leak (a seal gap "
                                    "'23.4 um' or a flow '3.03 L/min', at 270 bar unless '@ 200 bar' says "
                                    "otherwise), T (oil temperature) and fault parameters, e.g. "
                                    "'ps=345 bar, load=30 %, x=0 mm, leak=0 L/min, T=40 degC'.")] = DEFAULT_AT,
    sweep: Annotated[str | None, typer.Option("--sweep", metavar="KEY=START:STOP UNIT:COUNT", help="e.g. "
                                              "'leak=0:6 L/min:13' (flows at 270 bar).")] = None,
    params_file: Annotated[Path | None, typer.Option("--params-file", metavar="FILE.toml",
                                                     help="Calibrated parameters, TOML.")] = None,
    covariance_from: Annotated[Path | None, typer.Option(
        "--covariance-from", metavar="FIT_DIR", help="Fit result folder whose posterior covariance is propagated "
        "to Kp, omega_h, zeta_h and the margins (value ± U95).")] = None,
    overwrite: OverwriteOption = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Trim, linearise and analyse: Kq, Kc, Kp, the hydraulic mode, margins, bandwidth, the leakage feature.

    Printed in engineering units (bar/mm, (L/min)/bar, Hz, kN/mm); summary.json keeps SI with its unit legend.
    """
    from bench_data.results import check_output
    from workbench.cli.words import leakage_in_at
    from workbench.linear.folder import linearize_to_folder
    from workbench.linear.spec import parse_sweep
    from workbench.model.calibrated import calibration_statement
    from workbench.model.ehsa import default_model
    from workbench.model.parameters import FAULT_NAMES, ParameterSet

    params = ParameterSet.from_toml(params_file) if params_file is not None else ParameterSet.nominal()
    op, level = leakage_in_at(at, params, tuple(FAULT_NAMES))
    spec = parse_sweep(sweep, tuple(FAULT_NAMES)) if sweep else None
    inputs = [params_file] if params_file else []
    cov = None
    if covariance_from is not None:
        from workbench.linear.uncertainty import covariance_from_fit

        cov = covariance_from_fit(covariance_from, params.names)
        inputs += [covariance_from / "summary.json", covariance_from / "correlation.parquet"]
    check_output(out, inputs, overwrite=overwrite)  # before the model is built
    if level is not None:
        info(level.describe())
    config = {"at": at, "sweep": sweep, "params_file": str(params_file) if params_file else None,
              "covariance_from": str(covariance_from) if covariance_from else None,
              "leakage": level.to_dict() if level is not None else None}
    if (used := calibration_statement(params_file)) is not None:  # which values are calibrated, which nominal
        info(used.text)
        config["calibration"] = used.to_dict()
    summary = linearize_to_folder(default_model(), params, op, out, sweep=spec, config=config, inputs=inputs,
                                  overwrite=overwrite, progress=info, covariance=cov)
    from workbench.linear.spec import given_units

    typed = given_units(at, tuple(FAULT_NAMES))
    emit(engineering_summary(summary, out, level, spec, op=op, typed=typed), as_json, _render)


#: Headline figures in engineering units: SI key -> (printed name, unit, factor from SI). One frequency unit
#: (Hz): the angular frequencies of the summary are divided by 2 pi.
ENGINEERING = {
    "Kq": ("Kq", "(L/min)/mm", 6e4 * 1e-3),  # m^2/s = (m^3/s)/m -> (L/min)/mm
    "Kc": ("Kc", "(L/min)/bar", 6e4 * 1e5),  # m^3/(s Pa) -> (L/min)/bar
    "Kp": ("Kp", "bar/mm", 1e-5 * 1e-3),  # Pa/m -> bar/mm
    "Kp_system": ("Kp_system", "bar/mm", 1e-5 * 1e-3),
    "omega_h": ("f_h", "Hz", 1 / (2 * math.pi)),
    "omega_mode": ("f_mode", "Hz", 1 / (2 * math.pi)),
    "zeta_h": ("zeta_h", "1", 1.0),
    "gain_margin_db": ("gain_margin", "dB", 1.0),
    "phase_margin_deg": ("phase_margin", "deg", 1.0),
    "gain_crossover_hz": ("gain_crossover", "Hz", 1.0),
    "phase_crossover_hz": ("phase_crossover", "Hz", 1.0),
    "bandwidth_hz": ("bandwidth", "Hz", 1.0),
    "leak_feature": ("leak_feature", "um/bar", 1e6 * 1e5),  # m/Pa -> um/bar
    "spool_gain": ("spool_gain", "mm/mA", 1e3 * 1e-3),  # m/A -> mm/mA
    "spool_bandwidth_hz": ("spool_bandwidth", "Hz", 1.0),
    "min_dynamic_stiffness": ("min_dynamic_stiffness", "kN/mm", 1e-3 * 1e-3),  # N/m -> kN/mm
    "min_dynamic_stiffness_hz": ("min_dynamic_stiffness_at", "Hz", 1.0),
    "hydraulic_stiffness": ("hydraulic_stiffness", "kN/mm", 1e-3 * 1e-3),
    "seal_gap": ("seal_gap", "um", 1e6),
    "load_force": ("load", "kN", 1e-3),
    "delta_p": ("delta_p", "bar", 1e-5),
    "dKp_system_dleak": ("dKp_system/dleak", "(bar/mm)/(L/min)", 1e-5 * 1e-3 / 6e4),  # (Pa/m)/(m^3/s)
}
#: The sweep variable in engineering units: SI key of the sweep -> (unit, factor from SI).
SWEEP_ENGINEERING = {"leakage": ("L/min at 270 bar", 6e4), "seal_gap": ("um", 1e6),
                     "supply_pressure": ("bar", 1e-5), "return_pressure": ("bar", 1e-5),
                     "load_fraction": ("% of stall", 100.0), "load_force": ("kN", 1e-3),
                     "rod_position": ("mm", 1e3), "oil_temperature": ("degC", 1.0)}
SWEEP_SHOWN = ("Kp_system", "Kc", "omega_h", "zeta_h", "phase_margin_deg", "bandwidth_hz", "leak_feature")


def _eng(record: dict[str, Any], keys) -> dict[str, dict[str, Any]]:
    out = {}
    for key in keys:
        if key in ENGINEERING and isinstance(record.get(key), int | float):
            name, unit, factor = ENGINEERING[key]
            out[name] = {"value": float(record[key]) * factor, "unit": unit}
    return out


#: The operating point as printed: OperatingPoint attribute -> (printed name, SI unit, engineering unit).
OPERATING_POINT = {
    "supply_pressure": ("supply_pressure", "Pa", "bar"), "return_pressure": ("return_pressure", "Pa", "bar"),
    "load_fraction": ("load", "1", "% of stall"), "load_force": ("load", "N", "kN"),
    "rod_position": ("rod_position", "m", "mm"), "oil_temperature": ("oil_temperature", "K", "degC"),
}
#: Figures that echo a quantity of --at: figure name -> (OperatingPoint attribute the unit was typed for, SI unit).
TYPED_FIGURES = {"load": ("load", "N"), "seal_gap": ("leak", "m")}


def _as_typed(value_si: float, si_unit: str, typed: str | None, shown: dict[str, Any]) -> dict[str, Any]:
    """`shown` ({value, unit} in the engineering unit), or the value in the `typed` unit with `shown` under
    "engineering" when the user typed this quantity in another unit of the same dimension."""
    from bench_data.units import convert

    if not typed or typed == shown["unit"]:
        return shown
    try:
        value = convert(value_si, si_unit, typed)
    except Exception:  # noqa: BLE001 - typed in another quantity (a load in % shown in kN): the default
        return shown
    if abs(value - shown["value"]) <= 1e-12 * abs(value):  # the same unit spelled otherwise
        return shown
    return {"value": value, "unit": typed, "engineering": shown}


def operating_point_figures(op: Any, typed: dict[str, str]) -> dict[str, dict[str, Any]]:
    """The operating point of --at as printed: each quantity the user typed in the unit they typed, with the
    engineering default under "engineering"; the others in the engineering default (bar, % of stall or kN,
    mm, degC). The leakage is the separate `leakage` entry."""
    from bench_data.units import convert

    out: dict[str, dict[str, Any]] = {}
    for attr, (name, si_unit, eng_unit) in OPERATING_POINT.items():
        value = getattr(op, attr)
        if value is None:
            continue
        if si_unit == "1":
            out[name] = {"value": 100.0 * value, "unit": eng_unit}
            continue
        shown = {"value": convert(value, si_unit, eng_unit), "unit": eng_unit}
        out[name] = _as_typed(value, si_unit, typed.get("load" if attr == "load_force" else attr), shown)
    return out


def engineering_summary(summary: dict[str, Any], out: Path, level: Any = None, spec: Any = None, *,
                        op: Any = None, typed: dict[str, str] | None = None) -> dict[str, Any]:
    """What linearize prints and --json gives, by one rule: a quantity the user typed (in --at or --sweep) comes
    back in the unit they typed, with the engineering default next to it (`engineering`); every other figure
    is {value, unit} in its engineering unit (bar, mm, L/min, kN, bar/mm, ...); every frequency in Hz. The
    leakage in both spellings (the flow with its reference pressure), the sweep in the unit it was given."""
    typed = typed or {}
    figures = _eng(summary, ENGINEERING)
    for name, (attr, si_unit) in TYPED_FIGURES.items():
        key = next(k for k, v in ENGINEERING.items() if v[0] == name)
        if name in figures and attr in typed:
            figures[name] = _as_typed(float(summary[key]), si_unit, typed[attr], figures[name])
    result: dict[str, Any] = {"out": str(out), "figures": figures}
    if op is not None:
        result["operating_point"] = operating_point_figures(op, typed)
    if level is not None:
        result["leakage"] = {"text": level.describe(), **level.to_dict()}
    if spec is not None and summary.get("sweep"):
        variable = summary.get("sweep_variable", spec.key)
        unit = spec.unit or SWEEP_ENGINEERING.get(variable, ("", None))[0]
        if variable == "leakage":
            unit = f"{unit} at 270 bar"
        rows = []
        for record in summary["sweep"]:
            rows.append({"value": record["display_value"],
                         **{k: v["value"] for k, v in _eng(record, SWEEP_SHOWN).items()}})
        units = {ENGINEERING[k][0]: ENGINEERING[k][1] for k in SWEEP_SHOWN}
        result["sweep"] = {"variable": variable, "unit": unit, "units": units, "points": rows}
    result["warnings"] = list(summary.get("warnings", []))
    return result


def _figure_text(fig: dict[str, Any]) -> str:
    """`3000 psi (206.8 bar)`, `57.66 (L/min)/mm`, `0.05478` (dimensionless)."""
    unit = "" if fig["unit"] == "1" else f" {fig['unit']}"
    text = f"{fig['value']:.4g}{unit}"
    return f"{text} ({_figure_text(fig['engineering'])})" if "engineering" in fig else text


def _render(result: dict[str, Any]) -> None:
    from rich.table import Table

    table = Table(title=f"linearize -> {result['out']}", show_header=False)
    for name, fig in result.get("operating_point", {}).items():
        table.add_row(f"at: {name}", _figure_text(fig))
    for name, fig in result["figures"].items():
        table.add_row(name, _figure_text(fig))
    if "leakage" in result:
        table.add_row("leakage", result["leakage"]["text"].removeprefix("leakage "))
    stdout.print(table)
    if "sweep" in result:
        sw = result["sweep"]
        stdout.print(f"sweep of {sw['variable']} [{sw['unit']}]:", highlight=False, markup=False)
        names = ["value", *sw["units"]]
        heads = [sw["variable"], *(f"{n} [{u}]" if u != "1" else n for n, u in sw["units"].items())]
        widths = [max(10, len(h)) for h in heads]
        plain = {"highlight": False, "markup": False}
        stdout.print("  ".join(h.rjust(w) for h, w in zip(heads, widths, strict=True)), **plain)
        for row in sw["points"]:
            cells = (f"{row.get(k, float('nan')):.4g}" for k in names)
            stdout.print("  ".join(c.rjust(w) for c, w in zip(cells, widths, strict=True)), **plain)
    for warning in result["warnings"]:
        stdout.print(f"warning: {warning}", highlight=False, markup=False)
