"""Helpers the section builders share (not a section kind: the leading underscore keeps it out of the registry)."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from reports.folders import Folder
from reports.model import MISSING, Block, Figure, Heading, Paragraph, Section, Table
from reports.units import fmt

if TYPE_CHECKING:
    from reports.context import Context

#: One part of a section's content for one folder: a block, several blocks, or None (nothing to show).
Part = Callable[[Folder], "Block | Iterable[Block] | None"]


def flatten(obj: Any, prefix: str = "") -> list[tuple[str, str]]:
    """Nested configuration as sorted (dotted key, value) rows; lists of scalars stay on one row."""
    if isinstance(obj, Mapping):
        if not obj and prefix:
            return [(prefix, "{}")]
        rows: list[tuple[str, str]] = []
        for key in sorted(obj, key=str):
            rows.extend(flatten(obj[key], f"{prefix}.{key}" if prefix else str(key)))
        return rows
    if isinstance(obj, list) and any(isinstance(v, Mapping | list) for v in obj):
        rows = []
        for i, value in enumerate(obj):
            rows.extend(flatten(value, f"{prefix}[{i}]"))
        return rows
    if isinstance(obj, list):
        return [(prefix, ", ".join(fmt(v) for v in obj) or "[]")]
    return [(prefix, fmt(obj) if not isinstance(obj, str) else (obj or MISSING))]


def kv_table(caption: str, pairs: Iterable[tuple[str, Any]], *, head: tuple[str, str] = ("Item", "Value"),
             mono_values: bool = False, size: str = "normal") -> Table:
    rows = tuple((str(k), v if isinstance(v, str) else fmt(v)) for k, v in pairs)
    return Table(caption, head, rows, widths=(1, 2), mono=(1,) if mono_values else (), size=size)


def paired_table(caption: str, pairs: list[tuple[str, str]]) -> Table:
    """Many short (key, value) pairs in two column pairs, to halve the table's height."""
    half = (len(pairs) + 1) // 2
    left, right = pairs[:half], pairs[half:] + [("", "")] * (2 * half - len(pairs))
    rows = tuple((*a, *b) for a, b in zip(left, right, strict=True))
    return Table(caption, ("Item", "Value", "Item", "Value"), rows, widths=(1.3, 1, 1.3, 1), mono=(0, 2),
                 size="tiny")


def folder_heading(folder: Folder, folders: Sequence[Folder], level: int = 2) -> list[Block]:
    """A sub-heading naming the folder, only when a section covers more than one."""
    return [Heading(f"Result folder {folder.name}", level)] if len(folders) > 1 else []


def folder_section(ctx: Context, kind: str, title: str, folder_kinds: Sequence[str], intro: str | None,
                   parts: Sequence[Part]) -> Section | None:
    """The one skeleton of a section over result folders.

    Parameters
    ----------
    ctx : Context
        The report's context; the folders of `folder_kinds` are taken from it, in the order given.
    kind, title : str
        The section kind (its template part) and its heading.
    folder_kinds : sequence of str
        Result-folder kinds the section presents.
    intro : str or None
        The opening paragraph (None: none).
    parts : sequence of callables
        Called with each folder in turn, in this order; each returns a block, an iterable of blocks or None
        (a table the folder has no data for). Before them, a heading naming the folder when there are several.

    Returns
    -------
    Section or None
        None when the context holds no folder of those kinds.
    """
    folders = ctx.of_kind(*folder_kinds)
    if not folders:
        return None
    blocks: list[Block] = [Paragraph(intro)] if intro else []
    for folder in folders:
        blocks += folder_heading(folder, folders)
        for part in parts:
            made = part(folder)
            if made is None:
                continue
            items = [made] if isinstance(made, Block) else list(made)
            blocks += [b for b in items if b is not None]
    return Section(kind, title, tuple(blocks))


def named_figures(folder: Folder, captions: Mapping[str, str], width: str, *, every: bool = False) -> list[Figure]:
    """The folder's figures with the captions of `captions` (stem -> caption), the folder named after each: the
    stems of `captions` in that order, or with `every` every figure of the folder in its order (a stem not in
    `captions` captioned from its name)."""
    stems = folder.figure_stems() if every else list(captions)
    out = []
    for stem in stems:
        path = folder.figure(stem)
        if path is not None:
            out.append(Figure(f"{captions.get(stem) or caption_from_stem(stem)} ({folder.name})", path, width))
    return out


def caption_from_stem(stem: str) -> str:
    return stem.replace("_", " ").replace("-", " ").strip().capitalize()


def folder_figures(folder: Folder, *, skip: Iterable[str] = (), width: str = "72%") -> list[Figure]:
    """The folder's figures: those its summary lists under `figures` (with captions), else every SVG/PNG."""
    listed = folder.summary.get("figures")
    skip = set(skip)
    out = []
    if isinstance(listed, list) and listed:
        entries = [(e.get("file"), e.get("caption")) for e in listed if isinstance(e, dict)]
    else:
        entries = [(stem, None) for stem in folder.figure_stems()]
    for stem, caption in entries:
        if not isinstance(stem, str) or stem in skip:
            continue
        path = folder.figure(stem)
        if path is not None:
            text = caption if isinstance(caption, str) and caption else caption_from_stem(stem)
            out.append(Figure(f"{text} ({folder.name})", path, width))
    return out


def listing_text(obj: Any) -> str:
    return json.dumps(obj, indent=2, sort_keys=True, ensure_ascii=False)


def number_rows(summary: Mapping[str, Any], skip: Iterable[str] = ("kind",)) -> list[tuple[str, str]]:
    """Headline numbers of a summary (scalars, one level of nested objects), for a generic table."""
    skip = set(skip)
    rows = []
    for key in sorted(summary):
        value = summary[key]
        if key in skip:
            continue
        if isinstance(value, Mapping):
            rows.extend(
                (f"{key}.{k}", fmt(v)) for k, v in sorted(value.items())
                if isinstance(v, int | float | str | bool) or v is None
            )
        elif isinstance(value, int | float | str | bool) or value is None:
            rows.append((key, fmt(value)))
    return rows


def shown_path(path: str) -> str:
    """A path as the document shows it: relative to the working folder (where `workbench report` runs), so
    the document does not leak the machine's directory layout; a relative path is shown as given."""
    import os

    if not path or path == MISSING or not os.path.isabs(path):
        return path
    try:
        return os.path.relpath(path, Path.cwd())
    except ValueError:  # another drive (Windows)
        return path


def run_id(run: dict[str, Any]) -> str:
    """The run's test id, else its id in a fit summary, else its file name."""
    md = run.get("metadata") or {}
    ident = md.get("test_id") or run.get("id") or run.get("run")
    if ident:
        return str(ident)
    return Path(str(run["file"])).name if run.get("file") else MISSING
