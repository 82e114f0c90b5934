"""The registry of section kinds.

Every module of this package is one section kind. It defines

    KIND  = "calibration"   # the template part reports/templates/parts/<KIND>.typ lays it out
    ORDER = 60              # where it goes in the document (front matter < 20 <= body < 90 <= appendices)
    FOLDER_KINDS = ("fit",) # optional: result-folder kinds it presents (folders of no section's kind go to
                            # the "generic" section)
    def build(ctx: Context) -> Section | None   # None when the folders given have nothing for it

and is found by discovery: adding a section kind (fleet PHM, DOE) is one new module here plus one template
part, nothing else. Builders receive a `Context` (the folders, the metadata, the evaluated requirements) and
return document-model objects only.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from types import ModuleType

from reports.context import Context
from reports.model import Section


@dataclass(frozen=True)
class SectionKind:
    kind: str
    order: int
    build: Callable[[Context], Section | None]
    module: str
    folder_kinds: tuple[str, ...] = ()  # result-folder kinds this section presents (others go to "generic")


def _kind_of(module: ModuleType) -> SectionKind:
    for attr in ("KIND", "ORDER", "build"):
        if not hasattr(module, attr):
            raise TypeError(f"section module {module.__name__} lacks {attr}")
    return SectionKind(module.KIND, module.ORDER, module.build, module.__name__,
                       tuple(getattr(module, "FOLDER_KINDS", ())))


@cache
def section_kinds() -> tuple[SectionKind, ...]:
    """Every registered section kind, in document order."""
    kinds = [
        _kind_of(importlib.import_module(f"{__name__}.{info.name}"))
        for info in pkgutil.iter_modules(__path__)
        if not info.name.startswith("_")
    ]
    names = [k.kind for k in kinds]
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        raise TypeError(f"section kinds defined twice: {sorted(duplicates)}")
    return tuple(sorted(kinds, key=lambda k: (k.order, k.kind)))


def build_sections(ctx: Context) -> tuple[Section, ...]:
    """The sections the context has material for, in document order."""
    sections = []
    for kind in section_kinds():
        section = kind.build(ctx)
        if section is not None:
            if section.kind != kind.kind:
                raise TypeError(f"{kind.module} built a section of kind {section.kind!r}")
            sections.append(section)
    return tuple(sections)
