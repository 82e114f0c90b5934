"""Fleet PHM database (`phm-fleet` folders): the actuators, their flight hours and end of life, the production
tolerance scatter of the healthy units, the fault database and the feature trends along the wear campaign.

Everything is read from the folder (summary.json, truth.parquet, features.parquet and the figures the fleet
wrote); the report computes only summaries of those tables.
"""

from __future__ import annotations

from typing import Any

from reports.context import Context
from reports.folders import Folder
from reports.model import MISSING, Figure, Paragraph, Section, Table
from reports.sections._common import folder_section, named_figures
from reports.units import as_number, feature_label, feature_value, fmt

KIND = "fleet"
ORDER = 72
FOLDER_KINDS = ("phm-fleet",)

#: Figures the fleet writes (phm/fleet.py) -> caption.
FIGURES = {
    "feature_trend": "Leakage feature f_HALeak per flight along the wear campaign",
    "leakage_growth": "Internal leakage at 270 bar and 40 °C along the wear campaign",
}
#: Seed table A1 value of the Archard wear coefficient the accelerated-wear factor refers to (phm/fleet.py).
ARCHARD_TABLE = 1.7e-9


def _table(folder: Folder, name: str) -> Any | None:
    """A Parquet table of the folder (pandas), or None when the folder does not hold it."""
    from bench_data.results import read_table

    path = folder.file(f"{name}.parquet")
    return None if path is None else read_table(path)


def _list(summary: dict[str, Any], key: str) -> list[Any]:
    value = summary.get(key)
    return value if isinstance(value, list) else []


def actuator_table(folder: Folder) -> Table | None:
    """One row per actuator of the wear campaign: its wear coefficient, healthy seal gap and leakage (the first
    flight of truth.parquet), flights and flight hours flown, and its end of life."""
    s = folder.summary
    n = s.get("actuators")
    if not isinstance(n, int) or n < 1:
        return None
    truth = _table(folder, "truth")
    first: dict[int, tuple[Any, Any, int]] = {}
    if truth is not None and {"campaign", "actuator", "flight", "gap_um", "leak_lpm_270bar"} <= set(truth.columns):
        wear = truth[truth["campaign"] == "wear"].sort_values(["actuator", "flight"])
        for actuator, group in wear.groupby("actuator"):
            first[int(actuator)] = (group["gap_um"].iloc[0], group["leak_lpm_270bar"].iloc[0], len(group))
    archard, flown, eol = _list(s, "archard_coefficients"), _list(s, "flown_fh"), _list(s, "t_eol_fh")

    def at(values: list[Any], i: int) -> Any:
        return values[i] if i < len(values) else None

    rows = []
    for a in range(n):
        gap, leak, flights = first.get(a, (None, None, None))
        t_eol = at(eol, a)
        rows.append((str(a), fmt(at(archard, a), 3), fmt(gap, 3), fmt(leak, 3),
                     MISSING if flights is None else str(flights), fmt(at(flown, a), 4),
                     "not reached" if t_eol is None and at(flown, a) is not None else fmt(t_eol, 4)))
    return Table(f"Actuators of the wear campaign, {folder.name} (seal gap and leakage at the first flight)",
                 ("Actuator", "Archard coefficient", "Seal gap (µm)", "Leakage (L/min at 270 bar)", "Flights",
                  "Flown (FH)", "End of life (FH)"), tuple(rows), size="small")


def scatter_table(folder: Folder) -> Table | None:
    """Production-tolerance scatter of the healthy units: each feature's mean over an actuator's first flight of
    the wear campaign, across actuators (min, mean, max and the coefficient of variation)."""
    features = _table(folder, "features")
    names = [c for c in _list(folder.summary, "features") if isinstance(c, str)]
    if features is None or not names or not {"campaign", "actuator", "flight"} <= set(features.columns):
        return None
    names = [c for c in names if c in features.columns]
    wear = features[(features["campaign"] == "wear") & (features["flight"] == 0)]
    if wear.empty or not names:
        return None
    per_actuator = wear.groupby("actuator")[names].mean()
    rows = []
    for name in names:
        col = per_actuator[name]
        mean = float(col.mean())
        cv = float(col.std(ddof=1)) / abs(mean) if len(col) > 1 and mean else None
        rows.append((feature_label(name), *(fmt(feature_value(v, name)) for v in (float(col.min()), mean,
                                                                                 float(col.max()))),
                     MISSING if cv is None else f"{100 * cv:.1f}"))
    return Table(f"Tolerance scatter of the healthy units, {folder.name}: feature means over each actuator's "
                 f"first flight, across its {len(per_actuator)} actuators",
                 ("Feature", "Minimum", "Mean", "Maximum", "Spread (CV, %)"), tuple(rows), mono=(0,), size="small")


def fault_table(folder: Folder) -> Table | None:
    """The fault database: every mode's onset, mild and severe levels in its own unit."""
    levels, units = folder.summary.get("fault_levels"), folder.summary.get("fault_units")
    if not isinstance(levels, dict) or not levels:
        return None
    units = units if isinstance(units, dict) else {}
    rows = tuple(
        (mode, *(fmt((lv if isinstance(lv, dict) else {}).get(k)) for k in ("onset", "mild", "severe")),
         str(units.get(mode) or MISSING))
        for mode, lv in sorted(levels.items())
    )
    return Table(f"Fault database of {folder.name}: severities injected per mode", ("Fault mode", "Onset", "Mild",
                 "Severe", "Unit"), rows, mono=(0,), widths=(1.5, 0.6, 0.6, 0.6, 2.2), size="small")


def figures(folder: Folder) -> list[Figure]:
    return named_figures(folder, FIGURES, "75%", every=True)


def intro(folder: Folder) -> Paragraph:
    s = folder.summary
    windows = s.get("windows") if isinstance(s.get("windows"), dict) else {}
    factor = as_number(s.get("accelerated_wear_factor"))
    eol = _list(s, "t_eol_fh")
    reached = [t for t in eol if as_number(t) is not None]
    return Paragraph(
        f"{folder.name}: {fmt(s.get('actuators'))} actuators, each flying up to "
        f"{fmt(s.get('flight_hours_per_actuator'))} FH or until its end of life (leakage "
        f"{fmt(s.get('eol_leak_lpm_270bar'))} L/min at 270 bar); {len(reached)} of {len(eol)} reached it. "
        f"{fmt(s.get('flights'))} flights, {fmt(s.get('rows'))} feature windows of "
        f"{fmt(windows.get('length_s'))} s ({fmt(windows.get('per_phase'))} per flight phase, "
        f"{fmt(windows.get('rate_hz'))} Hz). Wear: Archard coefficients drawn around "
        f"{fmt(s.get('archard_mean'))}"
        + (f", {fmt(factor, 3)} times the parameter table's {ARCHARD_TABLE:g} (an accelerated-wear setting: "
           "the table's value needs thousands of flight hours to reach the seed's detection level)"
           if factor is not None else "")
        + ". The units are drawn from the production tolerances of the parameter table around the base unit.")


INTRO = ("The fleet database of the PHM chain (Actuators 2021, 10, 215, sections 4 and 5.3): simulated flights of "
         "a fleet of actuators whose piston seal wears to end of life, and a fault database of every Table-1 "
         "fault mode at three severities, from which the diagnosis and the prognosis are computed.")


def build(ctx: Context) -> Section | None:
    return folder_section(ctx, KIND, "Fleet database", FOLDER_KINDS, INTRO,
                          (intro, actuator_table, scatter_table, fault_table, figures))
