"""Deviations and anomalies: requirements not met or not demonstrated, parameters the runs do not determine,
solver warnings, excluded data. Each is listed once (the same finding reported by two sources is one row), with
the checker's disposition from the document file, or "open"."""

from __future__ import annotations

from collections.abc import Iterator

from reports.context import Context
from reports.model import MISSING, Paragraph, Section, Table

KIND = "deviations"
ORDER = 85

Row = tuple[str, str, str, str]  # category, folder, item, description


OPEN_DISPOSITION = "open"


def _requirements(ctx: Context) -> Iterator[Row]:
    for r in ctx.requirements:
        detail = f" ({r.note})" if r.note else ""
        if r.verdict == "FAIL":
            yield "Requirement not met", "—", r.id, f"{r.text}: value {r.value}, limit {r.limit}{detail}"
        elif r.verdict == "FLAGGED":
            yield ("Requirement flagged", "—", r.id,
                   f"{r.text}: value {r.value}, limit {r.limit}, margin {r.margin} inside the uncertainty "
                   f"{r.uncertainty}")
        elif r.verdict == "OPEN":
            yield "Requirement open", "—", r.id, f"not demonstrated by the folders given ({r.note or 'no value'})"


def _parameters(ctx: Context) -> Iterator[Row]:
    """Parameters the runs did not determine (the fit summary's `determination`)."""
    for f in ctx.of_kind("fit"):
        for p in f.summary.get("parameters") or []:
            if not isinstance(p, dict):
                continue
            determination = p.get("determination")
            if determination in ("not determined", "partly determined"):
                held = ("calibrated.toml keeps its nominal value" if p.get("used_value") == p.get("nominal")
                        else "calibrated.toml holds its estimate")
                reason = p.get("determination_reason") or "not determined by these runs"
                yield (f"Parameter {determination}", f.name, str(p.get("name", MISSING)), f"{reason}; {held}")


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


def _key(text: str) -> str:
    return " ".join(text.lower().replace(";", " ").split())


def deviations(ctx: Context) -> list[Row]:
    """Every finding once: a later row whose description repeats an earlier one's (a warning that restates a
    parameter's determination, the same warning in the solver's and the folder's list) is dropped."""
    rows: list[list[str]] = []
    seen: dict[tuple[str, str], list[str]] = {}  # (category, description) -> its row
    named: set[str] = set()  # parameters already listed
    for row in [*_evidence(ctx), *_requirements(ctx), *_parameters(ctx), *_warnings(ctx), *_excluded(ctx),
                *_software(ctx), *_units(ctx)]:
        category, folder, item, description = row
        if category == "Warning" and any(description.startswith(f"{name}:") and "identifiable" in description
                                         for name in named):
            continue  # the parameter's own row says it
        key = (category, _key(description))
        if key in seen:  # the same finding in another folder (or twice in one): one row naming the folders
            earlier = seen[key]
            if folder not in earlier[1].split(", "):
                earlier[1] = f"{earlier[1]}, {folder}"
            continue
        if category.startswith("Parameter "):
            named.add(item)
        seen[key] = [category, folder, item, description]
        rows.append(seen[key])
    return [(c, f, i, d) for c, f, i, d in rows]


def disposition(ctx: Context, item: str) -> str:
    return dict(ctx.meta.dispositions).get(item, OPEN_DISPOSITION)


def open_deviations(ctx: Context) -> list[Row]:
    return [r for r in deviations(ctx) if disposition(ctx, r[2]) == OPEN_DISPOSITION]


def build(ctx: Context) -> Section:
    rows = deviations(ctx)
    if not rows:
        return Section(KIND, "Deviations and anomalies", (Paragraph("No deviation or anomaly was recorded."),))
    table = Table("Deviations and anomalies", ("No.", "Category", "Folder", "Item", "Description", "Disposition"),
                  tuple((str(i), *row, disposition(ctx, row[2])) for i, row in enumerate(rows, 1)),
                  widths=(0.35, 1.2, 0.7, 1.1, 3, 1.1), size="small")
    still_open = len(open_deviations(ctx))
    return Section(KIND, "Deviations and anomalies", (
        Paragraph(f"{len(rows)} deviation(s) or anomalies recorded, {still_open} without a disposition (open). "
                  "A disposition is the checker's, given in the document file (`[[disposition]]`)."), table))
