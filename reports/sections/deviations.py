"""Deviations and anomalies: requirements not met, parameters not determined, solver warnings, excluded data."""

from __future__ import annotations

from collections.abc import Iterator

from reports.context import Context
from reports.model import MISSING, Paragraph, Section, Table

KIND = "deviations"
ORDER = 85

Row = tuple[str, str, str, str]  # category, folder, item, description


def _requirements(ctx: Context) -> Iterator[Row]:
    for r in ctx.requirements:
        if r.verdict == "FAIL":
            yield "Requirement not met", "—", r.id, f"{r.text}: value {r.value}, limit {r.limit}"
        elif r.verdict == "OPEN":
            yield "Requirement open", "—", r.id, f"not demonstrated by the folders given ({r.note or 'no value'})"


def _parameters(ctx: Context) -> Iterator[Row]:
    for f in ctx.of_kind("fit"):
        for p in f.summary.get("parameters") or []:
            if isinstance(p, dict) and p.get("determination") == "not determined":
                held = ("calibrated.toml keeps its nominal value" if p.get("used_value") == p.get("nominal")
                        else "calibrated.toml holds its estimate")
                yield ("Parameter not determined", f.name, str(p.get("name", MISSING)),
                       f"{p.get('determination_reason') or 'not determined by these runs'}; {held}")


def _warnings(ctx: Context) -> Iterator[Row]:
    for f in ctx.folders:
        solver = f.summary.get("solver") if isinstance(f.summary.get("solver"), dict) else {}
        if solver.get("converged") is False:
            yield "Solver did not converge", f.name, str(solver.get("name", "solver")), str(solver.get("status"))
        for source in (solver.get("warnings"), f.summary.get("warnings")):
            for w in source or []:
                yield "Warning", f.name, f.kind, str(w)


def _excluded(ctx: Context) -> Iterator[Row]:
    for f in ctx.folders:
        for e in f.summary.get("excluded") or []:
            if isinstance(e, dict):
                yield "Excluded data", f.name, str(e.get("run", MISSING)), str(e.get("reason") or MISSING)
        for r in f.summary.get("runs") or [] if f.kind == "fit" else []:
            if isinstance(r, dict) and r.get("role") == "excluded":
                yield "Excluded data", f.name, str(r.get("id", MISSING)), str(r.get("reason") or MISSING)
    for folder, run in ctx.bench_runs():
        if run.get("valid") is False:
            problems = "; ".join(str(p) for p in run.get("problems") or []) or "validation failed"
            yield "Invalid bench run", folder.name, str(run.get("file", MISSING)), problems


def _software(ctx: Context) -> Iterator[Row]:
    """Results from a modified or unidentified source tree cannot be reproduced from a commit."""
    for f in ctx.folders:
        commit = str(f.manifest["software"].get("git_commit") or "unknown")
        if commit == "unknown":
            yield "Unidentified software", f.name, "git commit", "the source tree's commit is not recorded"
        elif commit.endswith("-dirty"):
            yield ("Modified software", f.name, "git commit",
                   f"produced from uncommitted changes on {commit.removesuffix('-dirty')[:12]}")


def _units(ctx: Context) -> Iterator[Row]:
    units = ctx.units_under_test()
    if len(units) > 1:
        yield "Several units", "—", "—", "; ".join(f"{p} / {s} ({w})" for p, s, w in units)


def _evidence(ctx: Context) -> Iterator[Row]:
    for e in ctx.evidence:
        yield "UNVERIFIED EVIDENCE", e.folder, e.file.rsplit("/", 1)[-1], e.problem


def deviations(ctx: Context) -> list[Row]:
    return [*_evidence(ctx), *_requirements(ctx), *_parameters(ctx), *_warnings(ctx), *_excluded(ctx),
            *_software(ctx), *_units(ctx)]


def build(ctx: Context) -> Section:
    rows = deviations(ctx)
    if not rows:
        return Section(KIND, "Deviations and anomalies", (Paragraph("No deviation or anomaly was recorded."),))
    table = Table("Deviations and anomalies", ("No.", "Category", "Folder", "Item", "Description"),
                  tuple((str(i), *row) for i, row in enumerate(rows, 1)), widths=(0.4, 1.4, 1.1, 1.2, 3),
                  size="small")
    return Section(KIND, "Deviations and anomalies", (
        Paragraph(f"{len(rows)} deviation(s) or anomalies recorded; each needs a disposition by the checker."),
        table))
