"""The atlas of a sweep: a heat map of the question's main number over the first two axes.

The number is the envelope's first ``<key>_max`` (e.g. the certified w_LM), the certify
margin, or the region's k2_min. Where the SPEC has more axes, each cell shows the worst value
over them (the least certified bound, the largest margin or k2_min), so the map never looks
better than a point it stands for. A cell without a value (nothing certified) is grey.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from viscert.sweep.questions import cell
from viscert.sweep.spec import SweepSpec
from viscert.sweep.table import Row

#: Salt of the element ids in the SVG (matplotlib's default is a random uuid4).
SVG_SALT = "viscert"
#: Cells are annotated with their value up to this many per axis.
ANNOTATE_UP_TO = 12
FORMATS = ("png", "svg")


def quantity(spec: SweepSpec) -> tuple[str, bool]:
    """(column drawn, True when larger is better)."""
    q = spec.question
    if q.name == "envelope":
        return q.columns[1], True  # the first <key>_max
    if q.name == "certify":
        return "margin", False
    return "k2_min", False


def grid_of(
    spec: SweepSpec, rows: Sequence[Row]
) -> tuple[NDArray[np.float64], list[str], list[str]]:
    """The values on (first axis x second axis), the worst over the other axes; NaN: none."""
    column, larger_better = quantity(spec)
    axes = [key for key, _ in spec.axes] or ["point"]
    first = [cell(v) for v in spec.axes[0][1]] if spec.axes else [""]
    second = [cell(v) for v in spec.axes[1][1]] if len(spec.axes) > 1 else [""]
    grid = np.full((len(second), len(first)), np.nan)
    seen = np.zeros_like(grid, dtype=bool)
    for row in rows:
        i = first.index(row[axes[0]]) if spec.axes else 0
        j = second.index(row[axes[1]]) if len(spec.axes) > 1 else 0
        text = row[column]
        value = float(text) if text else math.nan
        old = grid[j, i]
        if not seen[j, i]:
            grid[j, i] = value
        elif math.isnan(value) or math.isnan(old):
            grid[j, i] = math.nan  # no value somewhere: the worst
        else:
            grid[j, i] = min(old, value) if larger_better else max(old, value)
        seen[j, i] = True
    return grid, first, second


def plot_atlas(spec: SweepSpec, rows: Sequence[Row], stem: Path) -> list[Path]:
    """Draw the atlas into ``stem``.png and ``stem``.svg; the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import rc_context

    column, larger_better = quantity(spec)
    grid, first, second = grid_of(spec, rows)
    names = [key for key, _ in spec.axes]
    fig, ax = plt.subplots(
        figsize=(1.0 + 0.6 * max(len(first), 6), 1.0 + 0.5 * max(len(second), 5))
    )
    cmap = matplotlib.colormaps["viridis" if larger_better else "viridis_r"].with_extremes(
        bad="0.8"
    )
    image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", cmap=cmap, aspect="auto")
    fig.colorbar(image, ax=ax, label=column)
    ax.set_xticks(range(len(first)), first, rotation=45 if len(first) > 6 else 0)
    ax.set_yticks(range(len(second)), second)
    ax.set_xlabel(names[0] if names else "")
    ax.set_ylabel(names[1] if len(names) > 1 else "")
    worst = f" (worst over {', '.join(names[2:])})" if len(names) > 2 else ""
    ax.set_title(f"{spec.question.name}: {column}{worst}")
    if len(first) <= ANNOTATE_UP_TO and len(second) <= ANNOTATE_UP_TO:
        for j in range(len(second)):
            for i in range(len(first)):
                text = "-" if math.isnan(grid[j, i]) else f"{grid[j, i]:.3g}"
                ax.text(i, j, text, ha="center", va="center", fontsize=7, color="w")
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in FORMATS:
        path = stem.with_suffix(f".{fmt}")
        metadata = {"Date": None} if fmt == "svg" else None  # the same rows, the same bytes
        with rc_context({"svg.hashsalt": SVG_SALT}):
            fig.savefig(path, dpi=120, bbox_inches="tight", metadata=metadata)
        paths.append(path)
    plt.close(fig)
    return paths
