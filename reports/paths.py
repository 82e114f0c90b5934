"""Paths into result summaries, as requirements name their values.

    fit:validation[*].fit.rod_position
    fit:parameters[determination=determined].estimate
    linearize:sweep[*].margins.phase_deg
    linearize:margins.gain_db

`KIND:` picks every result folder of that kind; then dotted keys descend into `summary.json`; a selector after
a key picks list items: `[*]` all, `[3]` one by index, `[key=value]` those whose `key` equals `value` (`true`,
`false`, `null`, numbers, or a bare string). A missing key is a missing value (MISSING_VALUE), except a
missing list under a selector, which simply holds no items. Each value found is a `Hit` that remembers the
object it was read
from, so a requirement can also read sibling fields (a tolerance band, an interval) of the same item.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from bench_data.errors import BadInputError

_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*")
_SELECTOR = re.compile(r"\[(\*|-?\d+|[A-Za-z_][A-Za-z0-9_\-]*=[^\]]+)\]")


class _Missing:
    """The value of a path that leads nowhere (a key the summary does not hold)."""

    def __repr__(self) -> str:
        return "MISSING"


MISSING_VALUE = _Missing()


@dataclass(frozen=True)
class Hit:
    label: str  # which item: "run_07", "folder fit / Kc", ... ("" when the path has no selector)
    value: Any  # the value found, or MISSING_VALUE
    parent: dict[str, Any] | None  # the object holding the final key (for sibling fields)


@dataclass(frozen=True)
class Step:
    key: str
    selectors: tuple[str, ...]


@dataclass(frozen=True)
class SummaryPath:
    kind: str
    steps: tuple[Step, ...]
    text: str

    def __str__(self) -> str:
        return self.text


def parse_path(text: str, where: str) -> SummaryPath:
    """Parse `KIND:key[sel].key...`; `where` names the requirement in the error."""
    kind, sep, rest = text.partition(":")
    if not sep or not kind.strip():
        raise BadInputError(where, f"source '{text}' must start with a result kind, e.g. 'fit:'")
    steps = []
    for part in rest.split("."):
        match = _KEY.match(part)
        if not match:
            raise BadInputError(where, f"source '{text}': bad key '{part}'")
        selectors, pos = [], match.end()
        while pos < len(part):
            sel = _SELECTOR.match(part, pos)
            if not sel:
                raise BadInputError(where, f"source '{text}': bad selector '{part[pos:]}'")
            selectors.append(sel.group(1))
            pos = sel.end()
        steps.append(Step(match.group(0), tuple(selectors)))
    return SummaryPath(kind.strip(), tuple(steps), text)


def _literal(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def item_label(item: Any, index: int, key: str) -> str:
    """How a list item is named in a table: its name, run, id, test id or file name, else `key[index]`."""
    if isinstance(item, dict):
        metadata = item.get("metadata") if isinstance(item.get("metadata"), dict) else {}
        for value in (item.get("name"), item.get("run"), item.get("id"), metadata.get("test_id"),
                      item.get("channel")):
            if isinstance(value, str | int) and value != "":
                return str(value)
        if isinstance(item.get("file"), str) and item["file"]:
            return item["file"].replace("\\", "/").rsplit("/", 1)[-1]
        if isinstance(item.get("display_value"), str) and item["display_value"]:
            return item["display_value"]  # a sweep point, as the user typed it ("3 L/min")
    return f"{key} point {index + 1}"


def _select(items: Sequence[Any], selector: str, label: str, key: str) -> Iterator[tuple[str, Any]]:
    def joined(item: Any, i: int) -> str:
        return f"{label}/{item_label(item, i, key)}" if label else item_label(item, i, key)

    if selector == "*":
        yield from ((joined(item, i), item) for i, item in enumerate(items))
    elif "=" in selector:
        key, _, raw = selector.partition("=")
        want = _literal(raw)
        yield from (
            (joined(item, i), item)
            for i, item in enumerate(items)
            if isinstance(item, dict) and item.get(key) == want
        )
    else:
        index = int(selector)
        if -len(items) <= index < len(items):
            yield joined(items[index], index % len(items)), items[index]


def resolve(path: SummaryPath, summaries: Iterable[tuple[str, dict[str, Any]]]) -> list[Hit]:
    """Every value `path` reaches in the given (folder name, summary) pairs of its kind."""
    summaries = list(summaries)
    hits: list[Hit] = []
    for folder, summary in summaries:
        prefix = folder if len(summaries) > 1 else ""
        frontier: list[tuple[str, Any, dict[str, Any] | None]] = [(prefix, summary, None)]
        for step in path.steps:
            advanced = []
            for label, node, _ in frontier:
                if not isinstance(node, dict) or step.key not in node:
                    # An absent list (a key with a selector) holds no items; an absent value is missing.
                    if not step.selectors:
                        advanced.append((label, MISSING_VALUE, node if isinstance(node, dict) else None))
                    continue
                values = [(label, node[step.key])]
                for selector in step.selectors:
                    values = [
                        picked
                        for lab, value in values
                        if isinstance(value, list)
                        for picked in _select(value, selector, lab, step.key)
                    ]
                advanced.extend((lab, value, node) for lab, value in values)
            frontier = advanced
        hits.extend(Hit(label, value, parent) for label, value, parent in frontier)
    return hits
