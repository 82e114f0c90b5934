"""Analysis of a sweep's table (computed here; drawn by `workbench.doe.plots`).

- `main_effects`: the mean response at every level of every factor (any design with repeated levels);
- `factorial_effects`: least squares on the factors coded to -1..+1 with every two-factor interaction;
  an effect is twice its coefficient (the classic high-minus-low effect of a two-level design);
- `response_surface`: the full quadratic model in coded units (composite designs: CCD, Box-Behnken), its R^2
  and stationary point;
- `sobol_indices`: first-order and total Sobol indices from a `saltelli` design (Saltelli 2010 / Jansen
  estimators of `scipy.stats.sobol_indices`), or first-order indices from any other space-filling design by the
  given-data (binned conditional mean) estimator.

`analyze_folder(folder)` picks what fits the folder's design and writes the tables and figures to
`folder/analysis/`, through `bench_data.results.amend_result_folder`: the folder must verify against its manifest
first, and its re-signed manifest then lists `analysis/` and records the step, so `workbench report` takes it.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench_data.errors import BadInputError


def _xy(table: Any, factors: Sequence[str], response: str, spans: dict[str, tuple[float, float]] | None = None
        ) -> tuple[np.ndarray, np.ndarray, dict[str, tuple[float, float]]]:
    """Coded factor matrix (-1..+1 over each factor's span) and the response, rows with a finite response."""
    for name in (*factors, response):
        if name not in table.columns:
            raise BadInputError(name, f"no column {name!r} in the table")
    y = np.asarray(table[response], dtype=float)
    keep = np.isfinite(y)
    X = np.column_stack([np.asarray(table[f], dtype=float) for f in factors])[keep]
    spans = dict(spans or {})
    coded = np.empty_like(X)
    for j, f in enumerate(factors):
        lo, hi = spans.get(f, (float(X[:, j].min()), float(X[:, j].max())))
        spans[f] = (lo, hi)
        coded[:, j] = 0.0 if math.isclose(lo, hi) else (2 * X[:, j] - (lo + hi)) / (hi - lo)
    return coded, y[keep], spans


def main_effects(table: Any, factors: Sequence[str], response: str) -> list[dict[str, Any]]:
    """Rows {factor, level, mean, count}: the mean response at each level of each factor (finite rows)."""
    y = np.asarray(table[response], dtype=float)
    keep = np.isfinite(y)
    rows = []
    for f in factors:
        x = np.asarray(table[f])[keep]
        for level in sorted(set(x.tolist()), key=lambda v: (isinstance(v, str), v)):
            m = x == level
            rows.append({"factor": f, "level": level, "mean": float(y[keep][m].mean()), "count": int(m.sum())})
    return rows


@dataclass(frozen=True)
class LinearModel:
    """A least-squares model in coded units: `terms` names, `coefficients`, fit quality and the coding spans."""

    response: str
    factors: tuple[str, ...]
    terms: tuple[str, ...]
    coefficients: np.ndarray
    r2: float
    residual_std: float
    spans: dict[str, tuple[float, float]]
    n: int

    def effects(self) -> dict[str, float]:
        """Term -> effect (twice the coefficient in coded units), without the intercept."""
        return {t: 2.0 * float(c) for t, c in zip(self.terms, self.coefficients, strict=True) if t != "1"}

    def predict(self, coded: np.ndarray) -> np.ndarray:
        return _basis(np.atleast_2d(coded), self.factors, self.terms) @ self.coefficients


def _terms(factors: Sequence[str], quadratic: bool) -> tuple[str, ...]:
    terms = ["1", *factors]
    terms += [f"{a}:{b}" for a, b in itertools.combinations(factors, 2)]
    if quadratic:
        terms += [f"{f}^2" for f in factors]
    return tuple(terms)


def _basis(X: np.ndarray, factors: Sequence[str], terms: Sequence[str]) -> np.ndarray:
    idx = {f: j for j, f in enumerate(factors)}
    cols = []
    for t in terms:
        if t == "1":
            cols.append(np.ones(len(X)))
        elif t.endswith("^2"):
            cols.append(X[:, idx[t[:-2]]] ** 2)
        elif ":" in t:
            a, b = t.split(":")
            cols.append(X[:, idx[a]] * X[:, idx[b]])
        else:
            cols.append(X[:, idx[t]])
    return np.column_stack(cols)


def _fit(table: Any, factors: Sequence[str], response: str, quadratic: bool,
         spans: dict[str, tuple[float, float]] | None) -> LinearModel:
    X, y, spans = _xy(table, factors, response, spans)
    terms = _terms(factors, quadratic)
    A = _basis(X, factors, terms)
    if len(y) < len(terms) or np.linalg.matrix_rank(A) < len(terms):
        raise BadInputError(response, f"{len(y)} finite points cannot determine the {len(terms)} terms of the "
                                      f"{'quadratic' if quadratic else 'interaction'} model")
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else 1.0
    dof = max(len(y) - len(terms), 1)
    return LinearModel(response, tuple(factors), terms, coef, r2, math.sqrt(float(resid @ resid) / dof), spans,
                       len(y))


def factorial_effects(table: Any, factors: Sequence[str], response: str,
                      spans: dict[str, tuple[float, float]] | None = None) -> LinearModel:
    """Main effects and two-factor interactions: y = b0 + sum b_i x_i + sum b_ij x_i x_j on coded x.

    `spans` maps a factor to the (low, high) coded -1 and +1 (default: its range in the table).
    """
    return _fit(table, factors, response, False, spans)


@dataclass(frozen=True)
class ResponseSurface:
    """A full quadratic model in coded units and its stationary point."""

    model: LinearModel
    stationary_coded: np.ndarray | None  # None when the quadratic part is singular
    stationary: dict[str, float] | None  # in the factors' units
    stationary_value: float | None
    kind: str  # "minimum", "maximum", "saddle" or "none"


def response_surface(table: Any, factors: Sequence[str], response: str,
                     spans: dict[str, tuple[float, float]] | None = None) -> ResponseSurface:
    """Fit y = b0 + b'x + x'Bx (coded x) and locate its stationary point x_s = -B^-1 b / 2."""
    model = _fit(table, factors, response, True, spans)
    k = len(factors)
    c = dict(zip(model.terms, model.coefficients, strict=True))
    b = np.array([c[f] for f in factors])
    B = np.zeros((k, k))
    for i, f in enumerate(factors):
        B[i, i] = c[f"{f}^2"]
    for (i, fi), (j, fj) in itertools.combinations(enumerate(factors), 2):
        B[i, j] = B[j, i] = c[f"{fi}:{fj}"] / 2
    try:
        xs = -0.5 * np.linalg.solve(B, b)
    except np.linalg.LinAlgError:
        return ResponseSurface(model, None, None, None, "none")
    eig = np.linalg.eigvalsh(B)
    kind = "minimum" if np.all(eig > 0) else "maximum" if np.all(eig < 0) else "saddle"
    units = {f: float((lo + hi) / 2 + x * (hi - lo) / 2) for f, x, (lo, hi) in
             zip(factors, xs, (model.spans[f] for f in factors), strict=True)}
    return ResponseSurface(model, xs, units, float(model.predict(xs)[0]), kind)


def sobol_saltelli(y: np.ndarray, n: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    """(first-order, total) indices from the responses of a `saltelli` design (rows A, B, AB_1..AB_d)."""
    from scipy.stats import sobol_indices as scipy_sobol

    y = np.asarray(y, dtype=float)
    if y.shape != (n * (d + 2),):
        raise BadInputError("table", f"a saltelli design of n={n}, d={d} has {n * (d + 2)} rows, got {y.size}")
    if not np.all(np.isfinite(y)):
        raise BadInputError("table", "Sobol indices need every point finite (some failed or are NaN)")
    f_A, f_B = y[:n].reshape(1, n), y[n:2 * n].reshape(1, n)
    f_AB = y[2 * n:].reshape(d, 1, n)
    res = scipy_sobol(func={"f_A": f_A, "f_B": f_B, "f_AB": f_AB}, n=n)
    return np.asarray(res.first_order).ravel(), np.asarray(res.total_order).ravel()


def sobol_given_data(X: np.ndarray, y: np.ndarray, bins: int | None = None) -> np.ndarray:
    """First-order indices Var(E[y | x_i]) / Var(y) by binning each x_i into `bins` equal-count bins (default
    sqrt(n), at least 2). The binned ratio of a factor without effect averages b = (bins - 1) / (n - 1) (the
    bins' means scatter by chance), so the ratio S is returned corrected as (S - b) / (1 - b), which can come
    out slightly negative for an inert factor."""
    X, y = np.asarray(X, float), np.asarray(y, float)
    n = len(y)
    bins = bins or max(2, int(round(math.sqrt(n))))
    var = float(np.var(y))
    out = []
    for j in range(X.shape[1]):
        order = np.argsort(X[:, j], kind="stable")
        groups = np.array_split(order, bins)
        means = np.array([y[g].mean() for g in groups])
        weights = np.array([len(g) for g in groups]) / n
        out.append(float(np.sum(weights * (means - y.mean()) ** 2)) / var if var > 0 else 0.0)
    b = (bins - 1) / (n - 1)
    return (np.array(out) - b) / (1 - b)


def sobol_indices(table: Any, factors: Sequence[str], response: str, design: str,
                  n: int | None = None) -> list[dict[str, Any]]:
    """Rows {factor, S1, ST}: Saltelli estimators for a `saltelli` design (`n` its base size), the given-data
    first-order estimator (ST None) for other space-filling designs."""
    if design == "saltelli":
        if n is None:
            raise BadInputError("n", "a saltelli design's base size n is needed")
        s1, st = sobol_saltelli(np.asarray(table[response], float), n, len(factors))
        return [{"factor": f, "S1": float(a), "ST": float(b)} for f, a, b in zip(factors, s1, st, strict=True)]
    X, y, _ = _xy(table, factors, response)
    s1 = sobol_given_data(X, y)
    return [{"factor": f, "S1": float(a), "ST": None} for f, a in zip(factors, s1, strict=True)]


# --- a doe folder ------------------------------------------------------------------------------------------


def analyze_folder(folder: str | Path, responses: Sequence[str] | None = None) -> dict[str, Any]:
    """Analyse a `doe` folder by its design and write `folder/analysis/` (JSON, Parquet tables, figures).

    Factorial and explicit designs: main effects (+ interactions when there are two or more numeric factors);
    CCD and Box-Behnken: main effects, interactions and the quadratic surface; space-filling designs: Sobol
    indices. Returns what `analysis/analysis.json` holds. The folder's manifest is amended to list `analysis/`
    (module docstring); a folder that does not verify against its manifest is refused (`BadInputError`).
    """
    import pandas as pd

    from bench_data.results import amend_result_folder, write_json
    from workbench.doe import plots
    from workbench.doe.designs import SPACE_FILLING
    from workbench.doe.responses import display_unit
    from workbench.doe.run import read_points

    folder = Path(folder)
    table = read_points(folder)
    sweep = json.loads((folder / "sweep.json").read_text(encoding="utf-8"))
    kind = sweep["design"]["type"]
    factors = [f for f in sweep["factors"] if f["kind"] != "scenario" or f["target"] != "scenario"]
    names = [f["name"] for f in factors]
    spans = {f["name"]: (f["low"], f["high"]) for f in factors if f["low"] is not None and f["high"] is not None}
    known = set(table.columns)
    wanted = list(responses) if responses else [r for r in _response_columns(table, sweep)]
    for r in wanted:
        if r not in known:
            raise BadInputError(r, f"no response column {r!r} in {folder / 'points.parquet'}")
    result: dict[str, Any] = {"design": kind, "factors": names, "responses": {}}
    figures: list[tuple[Any, str]] = []
    tables: dict[str, Any] = {}
    units = {name: info.get("unit", "") for name, info in (_summary_responses(folder)).items()}
    for r in wanted:
        unit, scale = display_unit(units.get(r, ""))
        entry: dict[str, Any] = {}
        finite = int(np.isfinite(np.asarray(table[r], float)).sum())
        entry["finite_points"] = finite
        if finite == 0:
            result["responses"][r] = entry
            continue
        if kind in SPACE_FILLING:
            rows = sobol_indices(table, names, r, kind, sweep["design"].get("n"))
            entry["sobol"] = rows
            tables[f"sobol_{r}"] = pd.DataFrame(rows)
            figures.append((plots.sobol_figure(rows, r), f"sobol_{r}"))
        else:
            me = main_effects(table, [f["name"] for f in sweep["factors"]], r)
            entry["main_effects"] = me
            tables[f"main_effects_{r}"] = pd.DataFrame(me).astype({"level": str})
            figures.append((plots.main_effects_figure(me, r, unit, scale), f"main_effects_{r}"))
            if len(names) >= 2:
                try:
                    lm = factorial_effects(table, names, r, spans)
                    entry["effects"] = lm.effects()
                    entry["effects_r2"] = lm.r2
                    figures.append((plots.interaction_figure(table, names, r, unit, scale), f"interactions_{r}"))
                except BadInputError as err:
                    entry["effects_error"] = err.what
            if kind in ("ccd", "box-behnken"):
                rs = response_surface(table, names, r, spans)
                entry["surface"] = {"terms": list(rs.model.terms), "coefficients": rs.model.coefficients,
                                    "r2": rs.model.r2, "stationary": rs.stationary,
                                    "stationary_value": rs.stationary_value, "kind": rs.kind}
                figures.append((plots.surface_figure(rs, names[:2], r, unit=unit, scale=scale), f"surface_{r}"))
        result["responses"][r] = entry

    def write(tmp: Path) -> None:
        for name, frame in tables.items():
            frame.to_parquet(tmp / f"{name}.parquet")
        write_json(tmp / "analysis.json", result)
        for fig, name in figures:
            _save(fig, tmp, name)

    try:
        # the folder's manifest lists analysis/ and records this step: the folder stays verifiable evidence
        amend_result_folder(folder, "analysis", write, command="doe analyze", config={"responses": wanted})
    finally:
        import matplotlib.pyplot as plt

        for fig, _ in figures:
            plt.close(fig)
    return result


def _summary_responses(folder: Path) -> dict[str, Any]:
    """The `responses` entry of the folder's summary.json (name -> {"unit": SI unit, ...}), {} when absent."""
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    responses = summary.get("responses") if isinstance(summary, dict) else None
    return {k: v for k, v in responses.items() if isinstance(v, dict)} if isinstance(responses, dict) else {}


def _response_columns(table: Any, sweep: dict[str, Any]) -> list[str]:
    skip = {"point", "status", "error", "attempts", "key"}
    names = {f["name"] for f in sweep["factors"]}
    return [c for c in table.columns if c not in skip and c not in names and
            not (c.endswith("_si") and c[:-3] in names)]


def _save(fig: Any, folder: Path, name: str) -> None:
    import matplotlib
    import matplotlib.pyplot as plt

    with matplotlib.rc_context({"svg.hashsalt": "ehsa-workbench"}):
        fig.savefig(folder / f"{name}.svg", format="svg", bbox_inches="tight", metadata={"Date": None})
        fig.savefig(folder / f"{name}.png", format="png", dpi=150, bbox_inches="tight",
                    metadata={"Software": None})
    plt.close(fig)
