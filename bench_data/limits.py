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
