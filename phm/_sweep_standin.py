"""TEMPORARY serial stand-in for `workbench.sweep.run_sweep` (same signature and result shape), used only until
the sweep engine of branch `doe` is merged. Delete this file then."""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class _Outcome:
    key: str
    point: dict
    status: str
    value: Any
    error: str | None

    @property
    def ok(self) -> bool:
        return self.status == "done"


@dataclass(frozen=True)
class _Result:
    outcomes: tuple
    done: int
    skipped: int
    failed: int

    def __iter__(self):
        return iter(self.outcomes)

    def __len__(self) -> int:
        return len(self.outcomes)

    def __getitem__(self, i):
        return self.outcomes[i]


def run_sweep(task, points, store, *, scheduler=None, workers=None, retries=2, progress=None):
    from workbench import __version__

    store = Path(store)
    store.mkdir(parents=True, exist_ok=True)
    outcomes, counts = [], {"done": 0, "skipped": 0, "failed": 0}
    t0 = time.monotonic()
    for i, point in enumerate(points):
        text = json.dumps({"p": point, "t": f"{task.__module__}:{task.__qualname__}", "v": __version__},
                          sort_keys=True)
        key = hashlib.sha256(text.encode()).hexdigest()
        path = store / f"{key}.pkl"
        if path.exists():
            rec = pickle.loads(path.read_bytes())
            if rec["status"] == "done":
                outcomes.append(_Outcome(key, dict(point), "done", rec["value"], None))
                counts["skipped"] += 1
                continue
        error = None
        for _ in range(retries + 1):
            try:
                value = dict(task(**point))
                break
            except Exception as exc:  # noqa: BLE001 - the stand-in mirrors the engine: record and go on
                error = f"{type(exc).__name__}: {exc}".splitlines()[0]
        else:
            value = None
        rec = {"status": "done" if error is None or value is not None else "failed", "value": value,
               "error": None if value is not None else error}
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        tmp.write_bytes(pickle.dumps(rec))
        tmp.replace(path)
        counts["done" if rec["status"] == "done" else "failed"] += 1
        outcomes.append(_Outcome(key, dict(point), rec["status"], rec["value"], rec["error"]))
        if callable(progress):
            progress(i + 1, len(points), time.monotonic() - t0)
    return _Result(tuple(outcomes), **counts)
