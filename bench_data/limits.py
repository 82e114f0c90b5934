"""Stated bounds on what one command may allocate, so an absurd size is a clear error, not a MemoryError.

`MEMORY_BUDGET_BYTES` is the memory one array set (all channels of a bench run, all outputs and states of a
simulation, the knots of a scenario's inputs) may take. 2 GiB: a quarter of the 8 GiB of a small workstation,
and 100x what the largest shipped use needs (the reference campaign's 18 s runs simulated at 4 kHz: ~72,000
samples x ~100 rows x 8 B = 58 MB). `check_samples` refuses a request beyond it before anything is allocated,
naming the argument and the budget.
"""

from __future__ import annotations

import math

from bench_data.errors import BadInputError

#: Memory one array set of a command may take (bytes); see the module docstring.
MEMORY_BUDGET_BYTES = 2 * 2**30


def check_samples(count: float, bytes_per_sample: float, where: str, what: str = "samples") -> int:
    """`count` as an int, or `BadInputError` naming `where` when it is not finite or `count * bytes_per_sample`
    exceeds `MEMORY_BUDGET_BYTES`.

    Parameters
    ----------
    count
        Number of samples (time points) the request implies, e.g. duration x rate.
    bytes_per_sample
        Memory each sample takes across all the rows stored for it (8 B x rows for float64).
    where
        The argument (or key) the size comes from, for the error.
    what
        What is counted, for the error ("samples", "knots", "steps").
    """
    if not math.isfinite(count) or count < 0:
        raise BadInputError(where, f"implies {count:g} {what}, not a finite count")
    need = count * bytes_per_sample
    if need > MEMORY_BUDGET_BYTES:
        raise BadInputError(where, f"implies {count:.3g} {what} ({need / 2**30:.3g} GiB), beyond the memory "
                                   f"budget of {MEMORY_BUDGET_BYTES / 2**30:g} GiB "
                                   "(bench_data.limits.MEMORY_BUDGET_BYTES)")
    return int(count)


#: Deepest nesting of lists and tables accepted in metadata read from a file (a run's metadata needs 3).
MAX_NESTING = 32


def check_nesting(value: object, where: str, limit: int = MAX_NESTING) -> None:
    """`BadInputError` naming `where` when `value` (parsed JSON/TOML: dicts and lists) nests deeper than `limit`
    (walked without recursion, so any depth is safe to check)."""
    stack = [(value, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, dict | list | tuple):
            if depth >= limit:
                raise BadInputError(where, f"is nested more than {limit} levels deep")
            children = node.values() if isinstance(node, dict) else node
            stack.extend((child, depth + 1) for child in children)
