"""Figures of a sweep's analysis (the numbers come from `workbench.doe.analysis`)."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np


def _figure(cols: int, size: tuple[float, float]):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, cols, figsize=size, squeeze=False)
    return fig, axes[0]


def _label(response: str, unit: str) -> str:
    return f"{response} ({unit})" if unit else response


def main_effects_figure(rows: Sequence[dict[str, Any]], response: str, unit: str = "", scale: float = 1.0):
    """One panel per factor: the mean response at each of its levels, times `scale` (SI to `unit`)."""
    factors = list(dict.fromkeys(r["factor"] for r in rows))
    fig, axes = _figure(len(factors), (3.2 * len(factors), 3.0))
    for ax, f in zip(axes, factors, strict=True):
        pts = [r for r in rows if r["factor"] == f]
        labels = [r["level"] for r in pts]
        x = labels if all(isinstance(v, (int, float)) for v in labels) else list(range(len(labels)))
        ax.plot(x, [r["mean"] * scale for r in pts], "o-")
        if x is not labels:
            ax.set_xticks(x, [str(v) for v in labels])
        ax.set_xlabel(f)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel(f"mean {_label(response, unit)}")
    fig.suptitle(f"main effects on {response}")
    fig.tight_layout()
    return fig


def interaction_figure(table: Any, factors: Sequence[str], response: str, unit: str = "", scale: float = 1.0):
    """One panel per factor pair: the mean response (times `scale`: SI to `unit`) against the first factor, a
    line per level of the second."""
    pairs = list(itertools.combinations(factors, 2))[:6]
    fig, axes = _figure(len(pairs), (3.4 * len(pairs), 3.0))
    y = np.asarray(table[response], dtype=float) * scale
    for ax, (a, b) in zip(axes, pairs, strict=True):
        xa, xb = np.asarray(table[a], float), np.asarray(table[b], float)
        for level in np.unique(xb):
            m = (xb == level) & np.isfinite(y)
            if not m.any():
                continue
            levels_a = np.unique(xa[m])
            ax.plot(levels_a, [y[m & (xa == v)].mean() for v in levels_a], "o-", label=f"{b}={level:g}")
        ax.set_xlabel(a)
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel(f"mean {_label(response, unit)}")
    fig.suptitle(f"interactions on {response}")
    fig.tight_layout()
    return fig


def surface_figure(surface: Any, pair: Sequence[str], response: str, others: float = 0.0, unit: str = "",
                   scale: float = 1.0):
    """Contours of the fitted quadratic over two factors (the others at coded `others`), in the factors' units,
    the response times `scale` (SI to `unit`)."""
    model = surface.model
    a, b = pair
    ia, ib = model.factors.index(a), model.factors.index(b)
    g = np.linspace(-1.0, 1.0, 41)
    A, B = np.meshgrid(g, g)
    X = np.full((A.size, len(model.factors)), others)
    X[:, ia], X[:, ib] = A.ravel(), B.ravel()
    Z = model.predict(X).reshape(A.shape) * scale
    (la, ha), (lb, hb) = model.spans[a], model.spans[b]
    fig, axes = _figure(1, (4.5, 3.8))
    ax = axes[0]
    cs = ax.contourf((la + ha) / 2 + A * (ha - la) / 2, (lb + hb) / 2 + B * (hb - lb) / 2, Z, levels=15)
    fig.colorbar(cs, ax=ax, label=_label(response, unit))
    ax.set_xlabel(a)
    ax.set_ylabel(b)
    ax.set_title(f"quadratic surface of {response} (R² = {model.r2:.3f})")
    fig.tight_layout()
    return fig


def sobol_figure(rows: Sequence[dict[str, Any]], response: str):
    """Bars of the first-order (and total, when known) Sobol indices."""
    fig, axes = _figure(1, (max(4.0, 0.9 * len(rows) + 2), 3.2))
    ax = axes[0]
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [r["S1"] for r in rows], 0.4, label="first order")
    if all(r.get("ST") is not None for r in rows):
        ax.bar(x + 0.2, [r["ST"] for r in rows], 0.4, label="total")
    ax.set_xticks(x, [r["factor"] for r in rows], rotation=30, ha="right")
    ax.set_ylabel("Sobol index")
    ax.set_title(f"Sobol indices of {response}")
    ax.legend()
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    return fig
