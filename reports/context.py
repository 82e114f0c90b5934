"""What every section builder is given: the folders, the document metadata, the evaluated requirements."""

from __future__ import annotations

import datetime as _dt
from collections import Counter
from dataclasses import dataclass
from typing import Any

from reports.folders import Folder
from reports.model import MISSING, DocumentRef, RequirementResult, Revision, Signatory, Verdict
from reports.requirements import RequirementSet

#: Reference documents every report cites (identifier, title, edition).
REFERENCE_DOCUMENTS = (
    DocumentRef("Actuators 2021, 10, 215", "A Case Study on the Detection and Prognosis of Internal Leakages in "
                "Electro-Hydraulic Flight Control Actuators (doi:10.3390/act10090215)", "2021"),
    DocumentRef("Merritt 1967", "H. E. Merritt, Hydraulic Control Systems, Wiley", "1st ed."),
    DocumentRef("Ljung 1999", "L. Ljung, System Identification: Theory for the User, Prentice Hall", "2nd ed."),
    DocumentRef("Saxena et al. 2010", "Metrics for Offline Evaluation of Prognostic Performance, IJPHM 1(1)",
                "2010"),
    DocumentRef("ISO 19005-3", "Document management - Electronic document file format for long-term "
                "preservation - Part 3: PDF/A-3", "2012"),
)


@dataclass(frozen=True)
class ReportMeta:
    """Who and what the document is about; everything the result folders cannot know."""

    title: str = "Electro-Hydraulic Servo-Actuator Test and Analysis Report"
    doc_number: str | None = None  # None: a DRAFT (marked on every page) until a number is given
    revision: str = "A"
    date: _dt.date | None = None  # None: the newest `created` of the manifests (deterministic)
    programme: str = "EHSA primary flight-control actuator"
    part_number: str | None = None  # None: from the bench-run metadata or the fit summary
    serial_number: str | None = None
    prepared: Signatory = Signatory("—", "Test engineer")
    checked: Signatory = Signatory("—", "Independent checker")
    approved: Signatory = Signatory("—", "Design authority")
    revisions: tuple[Revision, ...] = ()  # empty: one "first issue" entry for `revision`
    objective: str = (
        "Demonstrate, for the unit under test, that the calibrated EHSA model reproduces the unit's bench "
        "behaviour and that the unit's linearised position loop meets its stability requirements, and record the "
        "evidence (software, configuration, data and results) needed to reproduce every figure in this document."
    )
    scope: str = (
        "This document covers the result folders listed in the configuration and traceability section: bench "
        "data inspection, simulation, grey-box calibration and linearised pressure-gain analysis of one unit, as "
        "produced by the EHSA workbench. It states the verdict against the requirements listed in the applicable "
        "documents; it does not by itself constitute a qualification of the unit."
    )
    applicable_documents: tuple[DocumentRef, ...] = ()
    reference_documents: tuple[DocumentRef, ...] = REFERENCE_DOCUMENTS
    classification: str = "Company confidential"
    dispositions: tuple[tuple[str, str], ...] = ()  # (deviation item, the checker's disposition)


DRAFT = "DRAFT"


@dataclass(frozen=True)
class Context:
    folders: tuple[Folder, ...]
    meta: ReportMeta
    requirements: tuple[RequirementResult, ...]
    requirement_set: RequirementSet
    date: _dt.date
    attachments: tuple[tuple[str, str], ...] = ()  # (name in the PDF, description) of the attached files
    evidence: tuple[Any, ...] = ()  # reports.evidence.EvidenceProblem: files not verified (allow_modified)

    @property
    def doc_number(self) -> str:
        """The document number, or DRAFT when none was given."""
        return self.meta.doc_number or DRAFT

    def of_kind(self, *kinds: str) -> tuple[Folder, ...]:
        return tuple(f for f in self.folders if f.kind in kinds)

    def counts(self) -> dict[Verdict, int]:
        tally = Counter(r.verdict for r in self.requirements)
        return {v: tally[v] for v in ("PASS", "FAIL", "OPEN", "FLAGGED")}

    def verdict(self) -> Verdict:
        """FAIL if any requirement failed, OPEN if any is not shown, FLAGGED if any passed by less than its
        uncertainty, PASS only when all passed."""
        counts = self.counts()
        if counts["FAIL"]:
            return "FAIL"
        if counts["OPEN"] or not self.requirements:
            return "OPEN"
        return "FLAGGED" if counts["FLAGGED"] else "PASS"

    def bench_runs(self) -> list[tuple[Folder, dict[str, Any]]]:
        """Every run of every bench-inspect folder, with its folder."""
        return [
            (folder, run)
            for folder in self.of_kind("bench-inspect")
            for run in folder.summary.get("runs") or []
            if isinstance(run, dict)
        ]

    def provenance(self) -> dict[str, list[str]]:
        """Where the bench runs come from: "virtual bench" (metadata `extra.virtual_bench`), "synthetic sample"
        (a stimulus the writer marked synthetic), else "rig <name>" or "recorded" -> the run ids."""
        found: dict[str, list[str]] = {}
        for _, run in self.bench_runs():
            md = run.get("metadata") if isinstance(run.get("metadata"), dict) else {}
            extra = md.get("extra") if isinstance(md.get("extra"), dict) else {}
            if not md:
                continue
            if extra.get("virtual_bench") is True:
                source = "virtual bench"
            elif "synthetic" in str(md.get("stimulus") or "").lower():
                source = "synthetic sample"
            else:
                source = f"rig {extra['rig']}" if extra.get("rig") else "recorded"
            found.setdefault(source, []).append(str(md.get("test_id") or run.get("file") or "?"))
        return found

    def provenance_text(self) -> str:
        """One sentence on where the bench data come from (simulated data said so plainly)."""
        found = self.provenance()
        if not found:
            return "No bench-run metadata is among the result folders: the origin of the data is not stated."
        simulated = {k: v for k, v in found.items() if k in ("virtual bench", "synthetic sample")}
        parts = [f"{len(v)} run(s) from the {k}" if k in simulated else f"{len(v)} run(s) {k}"
                 for k, v in found.items()]
        text = "Data source: " + "; ".join(parts) + "."
        if simulated:
            text += (" Simulated runs were produced by the EHSA workbench's model of the bench, not recorded on a "
                     "physical unit: the results show what the workbench does with such data, not the behaviour "
                     "of "
                     "a unit.")
        return text

    def simulated_data(self) -> bool:
        return bool({"virtual bench", "synthetic sample"} & set(self.provenance()))

    def units_under_test(self) -> list[tuple[str, str, str]]:
        """Distinct (part number, serial number, where read) of the units in the folders.

        A record that leaves a field empty is the same unit as one that agrees on the fields it has (a run
        whose rig did not write the part number is not another unit).
        """
        records = [(run.get("metadata") or {}, f"{folder.name}: bench-run metadata")
                   for folder, run in self.bench_runs()]
        records += [(f.summary["unit"], f"{f.name}: summary") for f in self.of_kind("fit", "linearize", "simulate")
                    if isinstance(f.summary.get("unit"), dict)]
        units: list[list[str]] = []  # [part, serial, where]
        for record, where in records:
            part, serial = (str(record.get(k) or "") for k in ("part_number", "serial_number"))
            if not part and not serial:
                continue
            for unit in units:
                pairs = zip(unit[:2], (part, serial), strict=True)
                if all(not mine or not theirs or mine == theirs for mine, theirs in pairs):
                    unit[0], unit[1] = unit[0] or part, unit[1] or serial
                    break
            else:
                units.append([part, serial, where])
        return [(p or MISSING, s or MISSING, where) for p, s, where in units]

    def unit_identity(self) -> tuple[str, str]:
        """The unit the document is about: the option given, else the only unit found, else "—"."""
        units = self.units_under_test()
        found_part = units[0][0] if len(units) == 1 else MISSING
        found_serial = units[0][1] if len(units) == 1 else MISSING
        return (self.meta.part_number or found_part, self.meta.serial_number or found_serial)
