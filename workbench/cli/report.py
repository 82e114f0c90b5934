"""`workbench report`: a certification-style PDF/A-3b document from result folders.

A thin layer over `reports.build_report`; every folder and the requirements file are read and checked before
anything is rendered, and the PDF is written atomically (a bad input leaves no file).
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path
from typing import Annotated, Any

import typer

from bench_data.errors import BadInputError
from workbench.cli.common import JSON_OPTION, emit, info, stdout


def register(app: typer.Typer) -> None:
    app.command("report")(report_command)


def _date(text: str | None) -> _dt.date | None:
    if text is None:
        return None
    try:
        return _dt.date.fromisoformat(text)
    except ValueError:
        raise BadInputError("--date", f"not an ISO date (YYYY-MM-DD): {text!r}") from None


def report_command(
    result_dirs: Annotated[list[Path], typer.Argument(help="Result folders (bench inspect, simulate, fit, "
                                                           "linearize, ...); the sections follow from them.")],
    out: Annotated[Path, typer.Option("--out", "-o", metavar="FILE.pdf", help="The PDF to write.")],
    requirements: Annotated[Path | None, typer.Option(
        "--requirements", help="Requirements TOML (default: reports/requirements_default.toml).")] = None,
    document: Annotated[Path | None, typer.Option(
        "--document", help="Document TOML: title, number, signatories, revision history, documents, ...")] = None,
    doc_number: Annotated[str | None, typer.Option("--doc-number", help="Document number.")] = None,
    revision: Annotated[str | None, typer.Option("--revision", help="Document revision.")] = None,
    title: Annotated[str | None, typer.Option("--title", help="Document title.")] = None,
    programme: Annotated[str | None, typer.Option("--programme", help="Programme the item belongs to.")] = None,
    prepared: Annotated[str | None, typer.Option("--prepared", help="Name of the preparer.")] = None,
    checked: Annotated[str | None, typer.Option("--checked", help="Name of the independent checker.")] = None,
    approved: Annotated[str | None, typer.Option("--approved", help="Name of the approver.")] = None,
    part_number: Annotated[str | None, typer.Option(
        "--part-number", help="Item part number (default: from the bench-run metadata).")] = None,
    serial_number: Annotated[str | None, typer.Option(
        "--serial-number", help="Item serial number (default: from the bench-run metadata).")] = None,
    date: Annotated[str | None, typer.Option("--date", help="Document date YYYY-MM-DD (default: the newest "
                                                            "manifest's, so reruns give the same bytes).")] = None,
    allow_modified: Annotated[bool, typer.Option(
        "--allow-modified", help="Report folders whose files or inputs no longer match their manifests' SHA-256, "
                                 "listing each as a deviation (default: refuse them).")] = False,
    as_json: bool = JSON_OPTION,
) -> None:
    """Render result folders into a PDF/A-3b test report with requirement verdicts and attached manifests.

    Options given here override the --document file, which overrides the built-in defaults.
    """
    import dataclasses

    from reports import ReportMeta, build_report, load_meta

    meta = load_meta(document) if document is not None else ReportMeta()
    options = {"title": title, "doc_number": doc_number, "revision": revision, "date": _date(date),
               "programme": programme, "part_number": part_number, "serial_number": serial_number}
    names = {"prepared": prepared, "checked": checked, "approved": approved}
    changes: dict[str, Any] = {k: v for k, v in options.items() if v is not None}
    changes |= {k: dataclasses.replace(getattr(meta, k), name=v) for k, v in names.items() if v is not None}
    summary = build_report(result_dirs, out, requirements=requirements, meta=dataclasses.replace(meta, **changes),
                           allow_modified=allow_modified)
    info(f"wrote {summary.out} ({summary.pages} pages, verdict {summary.verdict})")
    emit(summary, as_json, _render)


def _render(summary: Any) -> None:
    from rich.table import Table

    colour = {"PASS": "green", "FAIL": "red", "OPEN": "yellow", "FLAGGED": "yellow"}[summary.verdict]
    table = Table(title=f"report {summary.doc_number} Rev. {summary.revision} -> {summary.out}", show_header=False)
    rows = (
        ("verdict", f"[{colour}]{summary.verdict}[/{colour}]"),
        ("requirements", f"{summary.passed} passed, {summary.failed} failed, {summary.open} open, "
                         f"{summary.flagged} flagged"),
        ("pages", str(summary.pages)),
        ("sections", str(len(summary.sections))),
        ("tables / figures", f"{summary.tables} / {summary.figures}"),
        ("attachments", ", ".join(summary.attachments)),
        ("sha256", summary.sha256),
    )
    for key, value in rows:
        table.add_row(key, value)
    stdout.print(table)
