"""Configuration and traceability: software, dependency versions, OS, configuration, input SHA-256, unit."""

from __future__ import annotations

from reports.context import Context
from reports.model import MISSING, Block, Heading, Paragraph, Section, Table
from reports.sections._common import flatten, shown_path
from reports.units import fmt

KIND = "configuration"
ORDER = 24


def _software(ctx: Context) -> list[Table]:
    folders = Table(
        "Result folders", ("Folder", "Kind", "Command", "Created", "Seed"),
        tuple((f.name, f.kind, str(f.manifest["command"]), str(f.manifest.get("created", MISSING)),
               fmt(f.manifest.get("seed"))) for f in ctx.folders),
        widths=(1.3, 1, 2.2, 1.5, 0.6), size="small",
    )
    software = Table(
        "Software that produced the results", ("Folder", "Workbench", "Git commit", "Python", "Operating system"),
        tuple((f.name, *(str(f.manifest["software"].get(k) or MISSING)
                         for k in ("workbench", "git_commit", "python", "os"))) for f in ctx.folders),
        widths=(1.1, 0.8, 2.4, 0.6, 2), mono=(2,), size="tiny",
    )
    return [folders, software]


def _dependencies(ctx: Context) -> Table:
    """One row per distribution; folders that disagree on a version are named beside each version."""
    versions: dict[str, dict[str, list[str]]] = {}
    for f in ctx.folders:
        deps = f.manifest["software"].get("dependencies") or {}
        for name, version in deps.items():
            versions.setdefault(name, {}).setdefault(str(version), []).append(f.name)
    rows = []
    for name in sorted(versions, key=str.lower):
        seen = versions[name]
        text = next(iter(seen)) if len(seen) == 1 else "; ".join(f"{v} ({', '.join(w)})" for v, w in seen.items())
        rows.append((name, text))
    return Table("Dependency versions", ("Distribution", "Version"), tuple(rows), widths=(1, 2), size="small")


def _inputs(ctx: Context) -> Table:
    rows = [(f.name, shown_path(str(path)), str(digest)) for f in ctx.folders
            for path, digest in sorted((f.manifest.get("inputs") or {}).items())]
    req = ctx.requirement_set
    rows.append(("(report)", shown_path(str(req.path.resolve())), req.sha256))
    return Table("Input files and their SHA-256", ("Folder", "File", "SHA-256"), tuple(rows),
                 widths=(0.7, 1.8, 3.5), mono=(1, 2), size="tiny")


def _unit(ctx: Context) -> Table:
    units = ctx.units_under_test() or [(MISSING, MISSING, "not recorded in the result folders")]
    part, serial = ctx.unit_identity()
    rows = [(p, s, where) for p, s, where in units]
    if (ctx.meta.part_number or ctx.meta.serial_number):
        rows.append((part, serial, "report options"))
    return Table("Identity of the unit under test", ("Part number", "Serial number", "Source"), tuple(rows),
                 widths=(1.2, 1.2, 2.5))


def _configurations(ctx: Context) -> list[Block]:
    blocks: list[Block] = [Heading("Configuration of each result folder")]
    for f in ctx.folders:
        rows = flatten(f.manifest.get("config") or {}) or [("(no configuration)", MISSING)]
        blocks.append(Table(f"Configuration of {f.name} ({f.kind})", ("Key", "Value"), tuple(rows),
                            widths=(2, 1.4), mono=(0,), size="small"))
    return blocks


def build(ctx: Context) -> Section:
    return Section(KIND, "Configuration and traceability", (
        Paragraph("Every result in this document comes from the result folders below. Each folder's manifest "
                  "is attached to this PDF (PDF/A-3 associated files) and listed in full in the appendix; the "
                  "SHA-256 digests identify the exact input files."),
        *_software(ctx), _dependencies(ctx), _inputs(ctx), _unit(ctx), *_configurations(ctx),
    ))
