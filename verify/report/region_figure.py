"""Figure of the gain region: certified polygon, sampled true boundary, chosen gains, limits."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
from viscert.gains.region import GainRegion
from viscert.report.figures import SVG_SALT

#: Margin around the search box, so points on its edge stay whole.
PLOT_PAD = 0.03
#: An edge whose two ends are this close (relative to the box) to one side of the box lies
#: on that side: it is the box, not a limit, and is not drawn as a limit line.
ON_BOX_RTOL = 1e-9
#: Line styles of successive limit lines (deterministic order: the order given).
LIMIT_STYLES = ("-", "--", "-.", ":")
#: Half width of the zoomed panel around the chosen gains, relative to the larger gain.
ZOOM_HALF_WIDTH = 0.6
#: Share of the figure's width left of the legend (one panel, two panels).
LEGEND_RIGHT = (0.78, 0.72)


def _draw(
    ax: Any,
    region: GainRegion,
    chosen: tuple[float, float] | None,
    extra_boundaries: dict[str, list[tuple[float, float]]],
    limits: tuple[tuple[str, tuple[tuple[float, float], ...]], ...],
    *,
    legend: bool,
    grid: tuple[tuple[float, float, bool], ...] = (),
    grid_label: str = "",
) -> None:
    """Everything of the figure on one axes; labels (for the legend) only if ``legend``."""

    def label(text: str | None) -> str | None:
        return text if legend else None

    if region.outer:
        outer = np.array(region.outer + region.outer[:1])
        ax.plot(outer[:, 0], outer[:, 1], "k--", lw=1.0, label=label("sampled true boundary"))
    if region.vertices:
        inner = np.array(region.vertices + region.vertices[:1])
        ax.fill(
            inner[:, 0],
            inner[:, 1],
            color="tab:green",
            alpha=0.3,
            label=label("certified region (CT)" if grid else "certified region"),
        )
        ax.plot(inner[:, 0], inner[:, 1], "o-", color="tab:green", ms=3, lw=1.0)
    for name, points in extra_boundaries.items():
        pts = np.array(points)
        if len(pts):
            ax.plot(pts[:, 0], pts[:, 1], lw=1.2, label=label(name))
    for index, (name, polygon) in enumerate(limits):
        style = LIMIT_STYLES[index % len(LIMIT_STYLES)]
        for j, (a, b) in enumerate(cut_edges(list(polygon), region.box)):
            ax.plot(
                [a[0], b[0]],
                [a[1], b[1]],
                color="tab:purple" if name.startswith("actuator") else "tab:orange",
                ls=style,
                lw=1.4,
                label=label(f"limit: {name}") if j == 0 else None,
            )
    if grid:
        ok = np.array([(a, b) for a, b, good in grid if good]).reshape(-1, 2)
        ax.plot(ok[:, 0], ok[:, 1], "s", color="tab:blue", ms=6, label=label(f"{grid_label}: yes"))
        no = np.array([(a, b) for a, b, good in grid if not good]).reshape(-1, 2)
        ax.plot(no[:, 0], no[:, 1], "x", color="0.4", ms=6, label=label(f"{grid_label}: no"))
    if chosen is not None:
        ax.plot([chosen[0]], [chosen[1]], "r*", ms=12, label=label("chosen gains"))
    if region.k2_min is not None:
        text = f"k2_min = {region.k2_min:.4g}"
        ax.axhline(region.k2_min, color="tab:blue", lw=0.8, ls=":", label=label(text))
    ax.set_xlabel("k1 [1/s]")
    ax.set_ylabel("k2 [1/s]")


def cut_edges(
    polygon: list[tuple[float, float]], box: tuple[float, float]
) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The edges of a closed ``polygon`` (the part of the box [0, k1_max] x [0, k2_max] a limit
    allows) that do not lie on the box's sides: the lines where that limit cuts the box."""
    tol = ON_BOX_RTOL * max(box)
    sides = ((0, 0.0), (0, box[0]), (1, 0.0), (1, box[1]))

    def on_side(a: tuple[float, float], b: tuple[float, float]) -> bool:
        return any(abs(a[i] - v) <= tol and abs(b[i] - v) <= tol for i, v in sides)

    ring = list(polygon) + list(polygon[:1])
    return [(a, b) for a, b in itertools.pairwise(ring) if not on_side(a, b)]


def plot_region(
    region: GainRegion,
    path: Path,
    *,
    title: str = "",
    chosen: tuple[float, float] | None = None,
    extra_boundaries: dict[str, list[tuple[float, float]]] | None = None,
    limits: tuple[tuple[str, tuple[tuple[float, float], ...]], ...] = (),
    grid: tuple[tuple[float, float, bool], ...] = (),
    grid_label: str = "sampled proof",
) -> list[Path]:
    """Draw ``region`` and save it as PNG and SVG next to ``path``; return the paths written.

    ``limits``: (name, allowed polygon) of the actuator and ultimate-set limits
    (:func:`viscert.gains.tuning.limit_polygons`); each is drawn as the lines where it cuts
    the box (:func:`cut_edges`), with a legend entry, so a reader sees which limit the
    chosen gains sit near; with the chosen gains and limits a second panel zooms in on them.
    ``grid``: (k1, k2, certified) points of a sampled-data proof
    (:mod:`viscert.gains.sampled_region`), drawn as squares (certified) and crosses (not):
    points, not a region (that safe set is not convex).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    zoom = chosen is not None and bool(limits)
    right = LEGEND_RIGHT[1] if zoom else LEGEND_RIGHT[0]
    fig, axes = plt.subplots(1, 2 if zoom else 1, figsize=(13.6 if zoom else 8.4, 4.8))
    axes = list(np.atleast_1d(axes))
    for i, ax in enumerate(axes):
        _draw(
            ax,
            region,
            chosen,
            extra_boundaries or {},
            limits,
            legend=i == 0,
            grid=grid,
            grid_label=grid_label,
        )
    ax = axes[0]
    pad = PLOT_PAD * max(region.box)
    ax.set_xlim(-pad, region.box[0] + pad)
    ax.set_ylim(-pad, region.box[1] + pad)
    ax.set_title(title or "certified gain region")
    if zoom and chosen is not None:
        half = ZOOM_HALF_WIDTH * max(chosen)
        axes[1].set_xlim(chosen[0] - half, chosen[0] + half)
        axes[1].set_ylim(chosen[1] - half, chosen[1] + half)
        axes[1].set_title("near the chosen gains")
    fig.legend(loc="upper left", bbox_to_anchor=(right, 0.95), fontsize=8, borderaxespad=0.0)
    fig.tight_layout(rect=(0.0, 0.0, right, 1.0))
    base = Path(path)
    written = []
    for suffix in (".png", ".svg"):
        out = base.with_suffix(suffix)
        out.parent.mkdir(parents=True, exist_ok=True)
        # No date and fixed element ids: the same region gives the same file.
        with matplotlib.rc_context({"svg.hashsalt": SVG_SALT}):
            fig.savefig(out, dpi=120, metadata={"Date": None} if suffix == ".svg" else None)
        written.append(out)
    plt.close(fig)
    return written
