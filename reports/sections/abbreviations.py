"""Abbreviations: the seed paper's Table A1 and the ones this document adds."""

from __future__ import annotations

from reports.context import REFERENCE_DOCUMENTS, Context
from reports.model import Section, Table

KIND = "abbreviations"
ORDER = 6

#: Table A1 of the seed paper (Actuators 2021, 10, 215), verbatim.
SEED_TABLE_A1 = {
    "ANN": "Artificial Neural Network",
    "C-BIT": "Continuous Built-In Test",
    "CRA": "Cumulative Relative Accuracy",
    "EHSA": "Electro-Hydraulic Servo Actuator",
    "FMECA": "Failure Mode, Effects, and Criticality Analysis",
    "I-BIT": "Interruptive Built-In Test",
    "LVDT": "Linear Variable Differential Transducer",
    "P-BIT": "Preflight Built-In Test",
    "PHM": "Prognostics and Health Management",
    "RA": "Relative Accuracy",
    "RUL": "Remaining Useful Life",
    "SVM": "Support Vector Machine",
}

#: Abbreviations of the workbench and of this document.
WORKBENCH = {
    "CI": "Confidence Interval",
    "DAE": "Differential-Algebraic Equations",
    "DOE": "Design of Experiments",
    "GN": "Gauss-Newton",
    "IPOPT": "Interior Point OPTimizer",
    "LM": "Levenberg-Marquardt",
    "MAP": "Maximum A Posteriori",
    "NRMSE": "Normalised Root-Mean-Square Error",
    "PDF/A": "Portable Document Format for Archiving (ISO 19005)",
    "PI": "Proportional-Integral",
    "RMS": "Root Mean Square",
    "SHA-256": "Secure Hash Algorithm, 256-bit digest",
    "SI": "International System of Units",
    "TOML": "Tom's Obvious Minimal Language (configuration file format)",
}


def build(ctx: Context) -> Section:
    rows = sorted(
        [(k, v, f"{REFERENCE_DOCUMENTS[0].ident}, Table A1") for k, v in SEED_TABLE_A1.items()]
        + [(k, v, "This document") for k, v in WORKBENCH.items()],
        key=lambda r: r[0].lower(),
    )
    table = Table("Abbreviations", ("Abbreviation", "Meaning", "Source"), tuple(rows), widths=(1, 3.2, 1.1),
                  size="small")
    return Section(KIND, "Abbreviations", (table,), part="front")
