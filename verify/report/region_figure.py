"""Figure of the gain region: certified polygon, sampled true boundary, chosen gains, limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from viscert.gains.region import GainRegion
from viscert.report.figures import SVG_SALT

#: Margin around the search box, so points on its edge stay whole.
PLOT_PAD = 0.03


def plot_region(
    region: GainRegion,
    path: Path,
    *,
    title: str = "",
    chosen: tuple[float, float] | None = None,
    extra_boundaries: dict[str, list[tuple[float, float]]] | None = None,
) -> list[Path]:
    """Draw ``region`` and save it as PNG and SVG next to ``path``; return the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.4, 4.8))
    if region.outer:
        outer = np.array(region.outer + region.outer[:1])
        ax.plot(outer[:, 0], outer[:, 1], "k--", lw=1.0, label="sampled true boundary")
    if region.vertices:
        inner = np.array(region.vertices + region.vertices[:1])
        ax.fill(inner[:, 0], inner[:, 1], color="tab:green", alpha=0.3, label="certified region")
        ax.plot(inner[:, 0], inner[:, 1], "o-", color="tab:green", ms=3, lw=1.0)
    for name, points in (extra_boundaries or {}).items():
        pts = np.array(points)
        if len(pts):
            ax.plot(pts[:, 0], pts[:, 1], lw=1.2, label=name)
    if chosen is not None:
        ax.plot([chosen[0]], [chosen[1]], "r*", ms=12, label="chosen gains")
    if region.k2_min is not None:
        ax.axhline(
            region.k2_min, color="tab:blue", lw=0.8, ls=":", label=f"k2_min = {region.k2_min:.4g}"
        )
    pad = PLOT_PAD * max(region.box)
    ax.set_xlim(-pad, region.box[0] + pad)
    ax.set_ylim(-pad, region.box[1] + pad)
    ax.set_xlabel("k1 [1/s]")
    ax.set_ylabel("k2 [1/s]")
    ax.set_title(title or "certified gain region")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    fig.tight_layout()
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
