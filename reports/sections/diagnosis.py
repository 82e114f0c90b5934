"""Fleet diagnosis (`phm-diagnosis` folders): the detection settings and thresholds, false alarms, the alarm
onsets per actuator and feature, the leakage at detection, and the classifier's confusion matrices at onset and
mild severity, beside the figures of Actuators 2021, 10, 215 (section 5.1-5.2).

Read from the folder only: summary.json, thresholds.parquet, alarms.parquet, confusion_onset.parquet,
confusion_mild.parquet and the figures the diagnosis wrote.
"""

from __future__ import annotations

from typing import Any

from reports.context import Context
from reports.folders import Folder
from reports.model import MISSING, Figure, Paragraph, Section, Table
from reports.sections._common import folder_section, named_figures
from reports.units import as_number, feature_label, feature_value, fmt, fmt_percent

KIND = "diagnosis"
ORDER = 73
FOLDER_KINDS = ("phm-diagnosis",)

#: The seed's fleet figures (Actuators 2021, 10, 215, section 5): mean leakage at detection, L/min at 270 bar,
#: and the classification rates at onset and mild severity.
SEED_DETECTION_LPM = 3.03
SEED_CLASSIFICATION_ONSET = 0.88
SEED_CLASSIFICATION_MILD = 0.998
#: Column labels of the confusion matrices (the full names head the rows).
SHORT = {"feedback_spring": "FS", "magnets": "TM", "jet_pipe_distortion": "JPD", "jet_pipe_blockage": "JPB",
         "lvdt_short": "LVDT", "internal_leakage": "IL", "standby_bypass_blockage": "SBB", "healthy": "H"}
#: Figures of the folder shown (the confusion matrices are shown as tables) -> caption.
FIGURES = {"feature_trends": "Features per flight against their thresholds along the wear campaign"}


def _table(folder: Folder, name: str) -> Any | None:
    from bench_data.results import read_table

    path = folder.file(f"{name}.parquet")
    return None if path is None else read_table(path)


def settings_table(folder: Folder) -> Table:
    cfg = folder.summary.get("config") if isinstance(folder.summary.get("config"), dict) else {}
    classifier = folder.summary.get("classifier") if isinstance(folder.summary.get("classifier"), dict) else {}
    split = str(classifier.get("split") or f"at most {fmt(cfg.get('cv_folds'))} folds by actuator")
    rows = (
        ("Baseline", f"{cfg.get('baseline', MISSING)}, first {fmt(cfg.get('baseline_fh'))} FH"
                     + (", per flight phase" if cfg.get("baseline_by_phase") else "")),
        ("Threshold quantile", fmt(cfg.get("quantile"))),
        ("Alarm when beyond the threshold", f"{fmt_percent(cfg.get('alarm_fraction'))} of the last "
                                            f"{fmt(cfg.get('running_window'))} {cfg.get('running_unit', '')}"),
        ("Direction", str(cfg.get("direction", MISSING)) + "".join(
            f"; {k} {v}" for k, v in sorted((cfg.get("directions") or {}).items()))),
        ("Classifier", f"linear SVM (QP, C = {fmt(cfg.get('C'))}), solver {folder.summary.get('solver', MISSING)}"
                       f" ({folder.summary.get('solver_status', MISSING)}), {split}"),
    )
    return Table(f"Detection and classification settings, {folder.name}", ("Setting", "Value"), rows,
                 widths=(1.3, 3))


def headline_table(folder: Folder) -> Table:
    """The fleet's detection and classification figures beside the seed's."""
    s = folder.summary
    healthy = s.get("healthy_flights")
    rows = (
        ("False alarms (alarmed healthy flights)",
         fmt(s.get("false_alarms")) + (f" of {fmt(healthy)}" if healthy is not None else ""), "0"),
        ("Wear actuators not detected", f"{fmt(s.get('missed_detections'))} of {fmt(s.get('wear_actuators'))}",
         MISSING),
        ("Mean leakage at detection (L/min at 270 bar)", fmt(s.get("mean_leakage_at_detection_lpm_270bar"), 3),
         fmt(SEED_DETECTION_LPM, 3)),
        ("Classification rate at onset severity", fmt_percent(s.get("classification_rate_onset")),
         fmt_percent(SEED_CLASSIFICATION_ONSET)),
        ("Classification rate at mild severity", fmt_percent(s.get("classification_rate_mild")),
         fmt_percent(SEED_CLASSIFICATION_MILD)),
    )
    return Table(f"Detection and classification of {folder.name} beside the seed's fleet "
                 "(Actuators 2021, 10, 215)",
                 ("Figure", "This fleet", "Seed"), rows, widths=(2.6, 1, 0.8))


def detections_table(folder: Folder) -> Table | None:
    detections = [d for d in folder.summary.get("detections") or [] if isinstance(d, dict)]
    if not detections:
        return None
    rows = tuple(
        (fmt(d.get("actuator")), fmt(d.get("t_detect_fh"), 4), fmt(d.get("leak_lpm_270bar_at_detection"), 3),
         str(d.get("predicted_mode") or MISSING),
         ", ".join(str(f) for f in d.get("detect_features") or []) or MISSING)
        for d in detections
    )
    return Table(f"Detection of each wear actuator, {folder.name} (first alarmed flight)",
                 ("Actuator", "Detected at (FH)", "Leakage (L/min at 270 bar)", "Classified as",
                  "Features in alarm"), rows, mono=(3, 4), size="small")


def onset_table(folder: Folder) -> Table | None:
    """Per wear actuator and feature, the flight hours of the first alarm (from alarms.parquet)."""
    alarms = _table(folder, "alarms")
    if alarms is None or not {"campaign", "actuator", "t_fh"} <= set(alarms.columns):
        return None
    features = [c.removeprefix("alarm_") for c in alarms.columns if c.startswith("alarm_f_")]
    wear = alarms[alarms["campaign"] == "wear"].sort_values(["actuator", "t_fh"])
    if wear.empty or not features:
        return None
    rows = []
    for actuator, group in wear.groupby("actuator"):
        cells = []
        for f in features:
            hit = group.loc[group[f"alarm_{f}"].astype(bool), "t_fh"]
            cells.append(fmt(float(hit.iloc[0]), 3) if len(hit) else MISSING)
        rows.append((str(int(actuator)), *cells))
    return Table(f"Alarm onsets along the wear campaign, {folder.name}: flight hours of each feature's first "
                 "alarm (— never)", ("Actuator", *features), tuple(rows), size="tiny")


def thresholds_table(folder: Folder) -> Table | None:
    """The thresholds of one baseline group (the pooled one, else the first actuator): lower .. upper per feature
    and flight phase, in the feature's display unit (`reports.units.FEATURE_UNITS`)."""
    th = _table(folder, "thresholds")
    if th is None or not {"actuator", "feature", "lower", "upper"} <= set(th.columns):
        return None
    group = -1 if (th["actuator"] == -1).any() else int(th["actuator"].min())
    sub = th[th["actuator"] == group]
    phases = list(dict.fromkeys(sub["phase"])) if "phase" in sub.columns else ["all"]
    rows = []
    for feature in dict.fromkeys(sub["feature"]):
        cells = []
        for phase in phases:
            row = sub[(sub["feature"] == feature) & ((sub["phase"] == phase) if "phase" in sub.columns else True)]
            if len(row):
                low, high = (feature_value(row[k].iloc[0], str(feature)) for k in ("lower", "upper"))
                cells.append(f"{fmt(low, 3)} .. {fmt(high, 3)}")
            else:
                cells.append(MISSING)
        rows.append((feature_label(str(feature)), *cells))
    who = "the pooled baseline" if group == -1 else f"actuator {group}'s baseline"
    return Table(f"Thresholds (lower .. upper) of {who}, {folder.name}", ("Feature", *phases), tuple(rows),
                 mono=(0,), size="tiny")


def confusion_table(folder: Folder, level: str) -> Table | None:
    cm = _table(folder, f"confusion_{level}")
    if cm is None or "true_mode" not in cm.columns:
        return None
    predicted = [c for c in cm.columns if c != "true_mode"]
    rows = []
    shades = []
    for _, row in cm.iterrows():
        counts = [int(row[c]) for c in predicted]
        total = sum(counts)
        rows.append((str(row["true_mode"]), *(str(c) for c in counts)))
        shades.append((None, *((c / total if total else None) for c in counts)))
    rate = folder.summary.get(f"classification_rate_{level}")
    legend = ", ".join(f"{SHORT.get(c, c)} {c}" for c in predicted)
    return Table(f"Confusion matrix at {level} severity, {folder.name} (rows: true mode, columns: predicted, "
                 f"{legend}; classification rate {fmt_percent(rate)})",
                 ("True mode", *(SHORT.get(c, c) for c in predicted)), tuple(rows), shades=tuple(shades),
                 mono=(0,), widths=(2.2, *([0.6] * len(predicted))), size="tiny")


def figures(folder: Folder) -> list[Figure]:
    return named_figures(folder, FIGURES, "80%")


def false_alarm_note(folder: Folder) -> Paragraph | None:
    """The actuators with false alarms, when there are any."""
    if not as_number(folder.summary.get("false_alarms")):
        return None
    which = ", ".join(str(a) for a in folder.summary.get("false_alarm_actuators") or [])
    return Paragraph(f"{folder.name}: false alarms on actuator(s) {which or MISSING}.")


INTRO = ("Detection against each actuator's healthy baseline (Actuators 2021, 10, 215, section 5.1, Eq. 8) and "
         "classification of the alarmed flights by a linear support-vector machine, cross-validated by actuator. "
         "A flight is scored at the severity its fault (or, on the wear campaign, its leakage) has reached.")


def build(ctx: Context) -> Section | None:
    return folder_section(ctx, KIND, "Fleet diagnosis", FOLDER_KINDS, INTRO, (
        settings_table, headline_table, detections_table, onset_table, thresholds_table,
        lambda f: confusion_table(f, "onset"), lambda f: confusion_table(f, "mild"), figures, false_alarm_note))
