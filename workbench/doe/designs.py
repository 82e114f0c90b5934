"""Designs: the points of a sweep, as rows of factor levels (in each factor's unit).

Factorial-type designs come from pyDOE3 (full and two-level fractional factorial, central composite,
Box-Behnken, Plackett-Burman) in coded units (-1 = `low`, +1 = `high`; a CCD's axial points lie at +-alpha);
space-filling designs from `scipy.stats.qmc` (optimised Latin hypercube, scrambled Sobol and Halton) in [0, 1]
mapped onto [`low`, `high`]; `saltelli` is the A, B, AB_i sample of Saltelli's Sobol-index estimator (built on
a scrambled Sobol sequence, N (d + 2) points), analysed by `workbench.doe.analysis.sobol_indices`; `points` takes
explicit rows. A full factorial uses each factor's `levels` (any number, text for `scenario`).

Every row is checked against the factors' bounds (`Factor.check_value`) when the design is built, so a design
whose axial points leave a parameter's bounds is refused before anything runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench_data.errors import BadInputError
from workbench.doe.factors import Factor, check_factors

DESIGNS = ("full-factorial", "fractional-factorial", "ccd", "box-behnken", "plackett-burman", "lhs", "sobol",
           "halton", "saltelli", "points")
#: Designs whose rows are coded -1..+1 (main effects, interactions, response surfaces).
CODED = ("fractional-factorial", "ccd", "box-behnken", "plackett-burman")
#: Space-filling designs (unit cube), analysed with Sobol indices.
SPACE_FILLING = ("lhs", "sobol", "halton", "saltelli")


@dataclass(frozen=True)
class Design:
    """The rows of a sweep: `rows[i][j]` is the level of `factors[j]` at point i, in the factor's unit.

    `coded` holds the coded (-1..1) or unit-cube (0..1) matrix when the design has one; `options` what built
    it (alpha, generator, seed, ...), recorded in the manifest.
    """

    kind: str
    factors: tuple[Factor, ...]
    rows: tuple[tuple[Any, ...], ...]
    coded: np.ndarray | None = None
    options: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.factors)

    def points_si(self) -> list[dict[str, Any]]:
        """Every row as {factor name: SI value} (what a sweep task receives)."""
        return [{f.name: f.to_si(v) for f, v in zip(self.factors, row, strict=True)} for row in self.rows]

    def records(self) -> list[dict[str, Any]]:
        """Every row as {factor name: level in its unit}."""
        return [dict(zip(self.names, row, strict=True)) for row in self.rows]


def _needs_range(factors: Sequence[Factor], kind: str) -> None:
    for f in factors:
        if f.categorical:
            raise BadInputError(f"factor {f.name}", f"a {kind} design needs numeric factors (use full-factorial "
                                                    "or points for a scenario factor)")
        if f.low is None or f.high is None:
            raise BadInputError(f"factor {f.name}", f"a {kind} design needs low and high")


def _finish(kind: str, factors: Sequence[Factor], rows: Sequence[Sequence[Any]], coded: np.ndarray | None,
            options: dict[str, Any]) -> Design:
    rows = tuple(tuple(float(v) if isinstance(v, (float, np.floating)) else v for v in r) for r in rows)
    for i, row in enumerate(rows):
        for f, v in zip(factors, row, strict=True):
            f.check_value(v, f"design row {i} ({kind}), factor {f.name}")
    if not rows:
        raise BadInputError("design", "has no points")
    return Design(kind, tuple(factors), rows, coded, options)


def _from_coded(factors: Sequence[Factor], coded: np.ndarray) -> list[list[float]]:
    """Coded -1..+1 -> levels: centre + coded * half-range."""
    out = []
    for row in coded:
        out.append([float((f.low + f.high) / 2 + c * (f.high - f.low) / 2)
                    for f, c in zip(factors, row, strict=True)])
    return out


def _from_unit(factors: Sequence[Factor], unit: np.ndarray) -> list[list[float]]:
    return [[float(f.low + u * (f.high - f.low)) for f, u in zip(factors, row, strict=True)] for row in unit]


def full_factorial(factors: Sequence[Factor]) -> Design:
    """Every combination of every factor's `levels` (pyDOE3 `fullfact`); the last factor varies fastest."""
    import pyDOE3

    check_factors(factors)
    for f in factors:
        if not f.levels:
            raise BadInputError(f"factor {f.name}", "a full-factorial design needs levels")
    counts = [len(f.levels) for f in factors]
    index = pyDOE3.fullfact(counts).astype(int)
    # fullfact varies the first column fastest; sort so the first factor varies slowest (reading order).
    order = np.lexsort(index.T[::-1])
    rows = [[f.levels[i] for f, i in zip(factors, r, strict=True)] for r in index[order]]
    return _finish("full-factorial", factors, rows, None, {})


def fractional_factorial(factors: Sequence[Factor], generator: str) -> Design:
    """A two-level fractional factorial (pyDOE3 `fracfact`), e.g. generator "a b ab" for 3 factors."""
    import pyDOE3

    check_factors(factors)
    _needs_range(factors, "fractional-factorial")
    words = generator.split()
    if len(words) != len(factors):
        raise BadInputError("design.generator", f"has {len(words)} words for {len(factors)} factors")
    try:
        coded = np.asarray(pyDOE3.fracfact(generator), dtype=float)
    except Exception as err:  # noqa: BLE001 - pyDOE3 raises ValueError/AssertionError on a bad generator
        raise BadInputError("design.generator", f"{generator!r} is not a valid generator ({err})") from None
    return _finish("fractional-factorial", factors, _from_coded(factors, coded), coded, {"generator": generator})


def central_composite(factors: Sequence[Factor], *, center: tuple[int, int] = (1, 1), alpha: str = "orthogonal",
                      face: str = "ccf") -> Design:
    """Central composite design (pyDOE3 `ccdesign`). `face` "ccf" keeps axial points on the faces (at low/high),
    "cci" scales the design inside low/high, "ccc" puts them at +-alpha beyond (they must fit the bounds)."""
    import pyDOE3

    check_factors(factors)
    _needs_range(factors, "ccd")
    if len(factors) < 2:
        raise BadInputError("design", "a ccd needs at least two factors")
    if face not in ("ccc", "cci", "ccf") or alpha not in ("orthogonal", "rotatable"):
        raise BadInputError("design", f"face must be ccc, cci or ccf and alpha orthogonal or rotatable "
                                      f"(got {face!r}, {alpha!r})")
    coded = np.asarray(pyDOE3.ccdesign(len(factors), center=center, alpha=alpha, face=face), dtype=float)
    return _finish("ccd", factors, _from_coded(factors, coded), coded,
                   {"center": list(center), "alpha": alpha, "face": face})


def box_behnken(factors: Sequence[Factor], *, center: int = 1) -> Design:
    """Box-Behnken design (pyDOE3 `bbdesign`, at least three factors)."""
    import pyDOE3

    check_factors(factors)
    _needs_range(factors, "box-behnken")
    if len(factors) < 3:
        raise BadInputError("design", "a box-behnken design needs at least three factors")
    coded = np.asarray(pyDOE3.bbdesign(len(factors), center=center), dtype=float)
    return _finish("box-behnken", factors, _from_coded(factors, coded), coded, {"center": center})


def plackett_burman(factors: Sequence[Factor]) -> Design:
    """Plackett-Burman screening design (pyDOE3 `pbdesign`)."""
    import pyDOE3

    check_factors(factors)
    _needs_range(factors, "plackett-burman")
    coded = np.asarray(pyDOE3.pbdesign(len(factors)), dtype=float)
    return _finish("plackett-burman", factors, _from_coded(factors, coded), coded, {})


def _qmc(kind: str, factors: Sequence[Factor], n: int, rng: np.random.Generator,
         optimization: str | None = None) -> Design:
    from scipy.stats import qmc

    check_factors(factors)
    _needs_range(factors, kind)
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise BadInputError("design.n", f"must be a whole number >= 2, got {n!r}")
    if not isinstance(rng, np.random.Generator):
        raise BadInputError("rng", "must be a numpy.random.Generator")
    d = len(factors)
    if kind == "lhs":
        sampler = qmc.LatinHypercube(d=d, optimization=optimization, rng=rng)
    elif kind == "sobol":
        sampler = qmc.Sobol(d=d, scramble=True, rng=rng)
    else:
        sampler = qmc.Halton(d=d, scramble=True, rng=rng)
    unit = sampler.random(n)
    return _finish(kind, factors, _from_unit(factors, unit), unit,
                   {"n": n, **({"optimization": optimization} if kind == "lhs" else {})})


def latin_hypercube(factors: Sequence[Factor], n: int, rng: np.random.Generator,
                    optimization: str | None = "random-cd") -> Design:
    """`n` points of an optimised Latin hypercube (`scipy.stats.qmc.LatinHypercube`, centred-discrepancy
    optimisation "random-cd" by default, or "lloyd", or None) over [low, high]."""
    if optimization not in (None, "random-cd", "lloyd"):
        raise BadInputError("design.optimization", f"use random-cd, lloyd or none, got {optimization!r}")
    return _qmc("lhs", factors, n, rng, optimization)


def sobol_sequence(factors: Sequence[Factor], n: int, rng: np.random.Generator) -> Design:
    """`n` points of a scrambled Sobol sequence (a power of two keeps its balance properties)."""
    return _qmc("sobol", factors, n, rng)


def halton_sequence(factors: Sequence[Factor], n: int, rng: np.random.Generator) -> Design:
    """`n` points of a scrambled Halton sequence."""
    return _qmc("halton", factors, n, rng)


def saltelli(factors: Sequence[Factor], n: int, rng: np.random.Generator) -> Design:
    """Saltelli's sample for Sobol indices: A, B (n points each, from one scrambled Sobol sequence of 2d
    dimensions) and AB_i (A with column i from B), N = n (d + 2) rows in the order A, B, AB_1, ..., AB_d."""
    from scipy.stats import qmc

    check_factors(factors)
    _needs_range(factors, "saltelli")
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise BadInputError("design.n", f"must be a whole number >= 2, got {n!r}")
    d = len(factors)
    base = qmc.Sobol(d=2 * d, scramble=True, rng=rng).random(n)
    A, B = base[:, :d], base[:, d:]
    blocks = [A, B]
    for i in range(d):
        AB = A.copy()
        AB[:, i] = B[:, i]
        blocks.append(AB)
    unit = np.vstack(blocks)
    return _finish("saltelli", factors, _from_unit(factors, unit), unit, {"n": n})


def explicit_points(factors: Sequence[Factor], rows: Sequence[Sequence[Any]]) -> Design:
    """The rows as given (levels in the factors' units, one value per factor)."""
    check_factors(factors)
    for i, r in enumerate(rows):
        if len(r) != len(factors):
            raise BadInputError(f"design.rows[{i}]", f"has {len(r)} values for {len(factors)} factors")
    return _finish("points", factors, [list(r) for r in rows], None, {})


def coded_matrix(design: Design) -> np.ndarray:
    """Numeric factor levels coded to -1..+1 over each factor's span (low/high, else its levels' range)."""
    cols = []
    for j, f in enumerate(design.factors):
        if f.categorical:
            raise BadInputError(f"factor {f.name}", "a scenario factor has no numeric coding")
        x = np.array([float(r[j]) for r in design.rows])
        lo, hi = (f.low, f.high) if f.low is not None and f.high is not None else (x.min(), x.max())
        cols.append(np.zeros_like(x) if math.isclose(lo, hi) else (2 * x - (lo + hi)) / (hi - lo))
    return np.column_stack(cols)
