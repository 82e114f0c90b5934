"""FMU export (`export-fmu` folders): the exported FMU, its identity and the checks run on it under FMPy."""

from __future__ import annotations

from pathlib import PurePath
from typing import Any

from reports.context import Context
from reports.folders import Folder
from reports.model import Block, Paragraph, Section, Table
from reports.sections._common import folder_section, kv_table
from reports.units import fmt

KIND = "fmu"
ORDER = 57
FOLDER_KINDS = ("export-fmu",)


def _identity(summary: dict[str, Any]) -> list[tuple[str, str]]:
    fmu, method = summary.get("fmu") or {}, summary.get("method") or {}
    times = fmu.get("times_s") or {}
    return [
        ("FMU file", PurePath(str(fmu.get("path", ""))).name), ("SHA-256", str(summary.get("fmu_sha256", ""))),
        ("FMI", str(method.get("fmi", ""))), ("platform of the binary", str(fmu.get("platform", ""))),
        ("units", "both (stand-by twin)" if fmu.get("standby") else "EHSA A alone, on the bench mass"),
        ("states / inputs / outputs", f"{fmu.get('n_states')} / {fmu.get('n_inputs')} / {fmu.get('n_outputs')}"),
        ("tunable parameters", str(fmu.get("n_parameters"))), ("leak flow", str(method.get("leak_flow", ""))),
        ("calibrated parameters from", str(summary.get("params_file") or "the nominal table")),
        ("build time (s)", fmt(times.get("total_s"))),
    ]


def _checks(folder_name: str, checks: dict[str, Any]) -> list[Block]:
    agreement = checks["agreement"]
    signals = list(agreement["signals"])
    rows = tuple(
        (name, *(f"{res['errors'][s]:.2e}" for s in signals), "PASS" if res["passed"] else "FAIL")
        for name, res in agreement["scenarios"].items()
    )
    seal = checks["seal_gap"]
    problems = checks["validation"]["problems"]
    return [
        Paragraph(f"Checks of {folder_name}: {'PASS' if checks['passed'] else 'FAIL'}. The FMPy validator "
                  f"reported {len(problems)} problem(s). The FMU, driven through FMPy's FMI 3 interface and "
                  "integrated by scipy's Radau, against `workbench simulate` (IDA) of the same inputs and "
                  f"parameters: the largest |FMU - simulate| / range per signal, tolerance "
                  f"{agreement['tolerance']:g}."),
        Table(f"Agreement of the FMU with the simulation, {folder_name}", ("scenario", *signals, "verdict"), rows,
              verdict_column=len(signals) + 1, size="small"),
        Paragraph(f"Seal gap doubled in the FMU: leak flow x{seal['fmu_ratio']:.4f}, in the model "
                  f"x{seal['model_ratio']:.4f} (worst relative difference {seal['worst_relative_error']:.1e})."),
    ]


def identity_table(folder: Folder) -> Table:
    return kv_table(f"The FMU of {folder.name}", _identity(folder.summary), mono_values=True)


def checks_blocks(folder: Folder) -> list[Block]:
    checks = folder.summary.get("checks")
    return _checks(folder.name, checks) if checks else [Paragraph(
        f"{folder.name}: exported without checks; its agreement with the model is not shown here.")]


INTRO = ("The calibrated actuator exported as an FMI 3.0 model-exchange FMU for other simulation tools: every "
         "parameter tunable (the production tolerances in the model description's annotations), the bench "
         "channels as outputs.")


def build(ctx: Context) -> Section | None:
    return folder_section(ctx, KIND, "FMU export", FOLDER_KINDS, INTRO, (identity_table, checks_blocks))
