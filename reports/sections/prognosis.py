"""Fleet prognosis (`phm-prognosis` folders): the remaining useful life (RUL) of every prognosed actuator against
time and in the alpha-lambda cone, the risk of failure, and the Saxena et al. 2010 metrics (RA, CRA, PH,
alpha-lambda) per actuator and for the fleet, beside the seed's figures (Actuators 2021, 10, 215, section 5.3).

Read from the folder only: summary.json, rul.parquet and the figures the prognosis wrote.
"""

from __future__ import annotations

from typing import Any

from reports.context import Context
from reports.folders import Folder
from reports.model import MISSING, Figure, Paragraph, Section, Table
from reports.sections._common import folder_section, named_figures
from reports.units import as_number, fmt, fmt_percent

KIND = "prognosis"
ORDER = 74
FOLDER_KINDS = ("phm-prognosis",)

#: The seed's fleet means (Actuators 2021, 10, 215, section 5.3), used when the folder does not restate them.
SEED = {"mean_RA": 0.882, "mean_CRA": 0.861, "mean_PH_FH": 44.6}
#: Figures the prognosis writes (phm/prognose.py) -> caption.
FIGURES = {
    "rul_vs_time": "Predicted RUL (median and 5-95 % interval) against the true RUL, per actuator, inside the "
                   "α-λ cone: (1 ± α) times the true RUL from the first prediction t_P to the end of life, "
                   "t_λ = t_P + λ (t_EoL − t_P) dotted",
    "alpha_lambda": "Alpha-lambda: the RUL predictions (median, 5-95 %) normalised by the time from the first "
                    "prediction to the end of life, inside the cone of ± α about the true RUL",
    "risk_of_failure": "Risk of failure: probability of reaching the hazard zone by a given time",
}


def _verdict(value: Any) -> str:
    return MISSING if not isinstance(value, bool) else ("pass" if value else "fail")


def actuator_table(folder: Folder) -> Table | None:
    actuators = [a for a in folder.summary.get("actuators") or [] if isinstance(a, dict)]
    if not actuators:
        return None
    rows = tuple(
        (fmt(a.get("actuator")), fmt(a.get("t_detect_fh"), 4), fmt(a.get("t_eol_fh"), 4),
         fmt(a.get("predictions")), fmt_percent(a.get("RA")), fmt_percent(a.get("CRA")), fmt(a.get("PH_FH"), 3),
         _verdict(a.get("alpha_lambda")),
         "prognosed" if a.get("prognosed") else str(a.get("reason") or "not prognosed"))
        for a in actuators
    )
    return Table(f"Prognosis of each wear actuator, {folder.name}",
                 ("Actuator", "Detected (FH)", "End of life (FH)", "Predictions", "RA", "CRA", "PH (FH)", "α-λ",
                  "Status"), rows, widths=(0.6, 0.8, 0.8, 0.8, 0.8, 0.9, 0.6, 0.4, 1.8), size="small")


def fleet_table(folder: Folder) -> Table:
    s = folder.summary
    seed = s.get("seed_reference") if isinstance(s.get("seed_reference"), dict) else {}
    ref = {k: seed.get(k, v) for k, v in SEED.items()}
    rows = (
        ("Relative accuracy RA at λ", fmt_percent(s.get("mean_RA")), fmt_percent(ref["mean_RA"])),
        ("Cumulative relative accuracy CRA", fmt_percent(s.get("mean_CRA")), fmt_percent(ref["mean_CRA"])),
        ("Prognostic horizon PH (FH)", fmt(s.get("mean_PH_FH"), 3), fmt(ref["mean_PH_FH"], 3)),
        ("α-λ pass rate", fmt_percent(s.get("alpha_lambda_pass_rate")), MISSING),
        ("Actuators scored", fmt(s.get("actuators_scored")), MISSING),
    )
    return Table(f"Fleet means of the prognostic metrics, {folder.name}, beside the seed's fleet "
                 "(Actuators 2021, 10, 215)", ("Metric", "This fleet", "Seed"), rows, widths=(2.4, 1, 0.8))


def rul_table(folder: Folder, limit: int = 40) -> Table | None:
    """The RUL predictions (rul.parquet), at most `limit` rows evenly spread."""
    from bench_data.results import read_table

    path = folder.file("rul.parquet")
    if path is None:
        return None
    rul = read_table(path)
    needed = {"actuator", "t_fh", "rul_mean_fh", "rul_q05_fh", "rul_q95_fh", "true_rul_fh"}
    if rul.empty or not needed <= set(rul.columns):
        return None
    rul = rul.sort_values(["actuator", "t_fh"]).reset_index(drop=True)
    step = max(1, -(-len(rul) // limit))
    shown = rul.iloc[::step]
    alpha = as_number(folder.summary.get("alpha"))
    rows = []
    for _, r in shown.iterrows():
        true = as_number(r["true_rul_fh"])
        inside = MISSING
        if true is not None and alpha is not None:
            inside = "yes" if (1 - alpha) * true <= r["rul_mean_fh"] <= (1 + alpha) * true else "no"
        rows.append((str(int(r["actuator"])), fmt(r["t_fh"], 4), fmt(r["rul_mean_fh"], 4),
                     f"{fmt(r['rul_q05_fh'], 3)} .. {fmt(r['rul_q95_fh'], 3)}", fmt(true, 4), inside))
    note = "" if step == 1 else f", every {step}th of {len(rul)}"
    return Table(f"RUL predictions, {folder.name}{note} (FH)",
                 ("Actuator", "Time (FH)", "RUL mean", "90 % interval", "True RUL", "Mean within ±α"), tuple(rows),
                 size="tiny")


def figures(folder: Folder) -> list[Figure]:
    """The prognosis figures; the captions of the cone figures state the folder's α and λ."""
    s = folder.summary
    stated = f"; α = {fmt(s.get('alpha'))}, λ = {fmt(s.get('lam'))}"
    captions = {k: v + stated if k in ("rul_vs_time", "alpha_lambda") else v for k, v in FIGURES.items()}
    return named_figures(folder, captions, "75%")


def intro(folder: Folder) -> Paragraph:
    s = folder.summary
    zone = s.get("hazard_zone_lpm_270bar") if isinstance(s.get("hazard_zone_lpm_270bar"), list) else []
    zone_text = f"{fmt(zone[0], 3)} to {fmt(zone[1], 3)} L/min" if len(zone) == 2 else MISSING
    return Paragraph(
        f"{folder.name}: end of life at {fmt(s.get('eol_leak_lpm_270bar'))} L/min at 270 bar (hazard zone "
        f"{zone_text}); metrics with α = {fmt(s.get('alpha'))}, β = {fmt(s.get('beta'))}, "
        f"λ = {fmt(s.get('lam'))}. "
        "RA is the relative accuracy at λ of the way from the first prediction to the end of life, CRA its mean "
        "over all predictions, PH the time before the end of life from which the predictions stay within "
        "± α t_EoL of the true RUL (Saxena et al. 2010).")


INTRO = ("Every actuator whose detection was classified as internal leakage is tracked by a particle filter with "
         "an RLS-tuned degradation model, and its remaining useful life predicted at every flight from the "
         "detection until its end of life (Actuators 2021, 10, 215, sections 4.3 and 5.3).")


def build(ctx: Context) -> Section | None:
    return folder_section(ctx, KIND, "Fleet prognosis", FOLDER_KINDS, INTRO,
                          (intro, fleet_table, actuator_table, rul_table, figures))
