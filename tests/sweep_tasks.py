"""Cheap tasks for the sweep-engine tests (importable by dask workers: the tests folder is on their path)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np


def square(x: float, delay: float = 0.0) -> dict:
    """x^2, its worker's process id, after `delay` seconds."""
    if delay:
        time.sleep(delay)
    return {"y": x * x, "arr": np.arange(3) * x, "pid": os.getpid()}


def fail_on(x: float, bad: float) -> dict:
    """Raises for x == bad (every time), x + 1 otherwise."""
    if x == bad:
        raise ValueError(f"x = {x} is the bad point")
    return {"y": x + 1.0}


def flaky(x: float, marker: str) -> dict:
    """Raises the first time it runs on a point (a marker file remembers), succeeds the second time."""
    path = Path(marker) / f"flaky-{x}"
    if not path.exists():
        path.write_text("seen")
        raise RuntimeError("transient failure")
    return {"y": 2.0 * x}


def die_once(x: float, marker: str, victim: float) -> dict:
    """Kills its own worker process (os._exit) the first time it runs on `victim`, then succeeds."""
    path = Path(marker) / f"died-{x}"
    if x == victim and not path.exists():
        path.write_text(str(os.getpid()))
        os._exit(13)
    return {"y": 3.0 * x, "pid": os.getpid()}


def not_a_mapping(x: float) -> list:
    return [x]


def count_tasks(x: float) -> dict:
    """How many tasks the scheduler holds while this one runs."""
    from distributed import get_client

    time.sleep(0.02)
    n = get_client().run_on_scheduler(_scheduler_tasks)
    return {"tasks": n}


def _scheduler_tasks(dask_scheduler) -> int:
    return len(dask_scheduler.tasks)
