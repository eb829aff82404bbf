"""Figure of the invariance kernel: x-y slices at several beta, inner / unknown / outside.

Green: proved inside (a certified member). Red: a grid state from which a screened leader
signal, replayed with the exact law, leaves K (within a replay budget). Grey: the rest of K
(unknown). Black: K's outline (max_k h_k = 0). Rendered to bytes (SVG or PNG, no date, fixed
SVG ids) so the caller can write the file atomically.
"""

from __future__ import annotations

import io
import math

import numpy as np
from viscert.models.numeric import cartesian_to_polar, constraint_values, scenario_vector
from viscert.models.parameters import Scenario
from viscert.reachability.kernel import InnerEstimate, find_witness
from viscert.report.figures import SVG_SALT

#: beta of the slices [rad].
SLICE_BETAS = (-0.35, 0.0, 0.35)
#: Grid points per axis of a slice.
SLICE_GRID = 41
#: Wall time [s] for the replays that colour states red (the rest stays grey).
WITNESS_BUDGET = 10.0


def kernel_figure(scenario: Scenario, inner: InnerEstimate, fmt: str) -> bytes:
    """The figure as SVG or PNG bytes (``fmt`` "svg" or "png")."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    L = scenario.sensor.L_s
    params = scenario_vector(scenario)
    axis = np.linspace(-L, L, SLICE_GRID)
    fine = np.linspace(-L, L, 4 * SLICE_GRID)
    fig, axes = plt.subplots(1, len(SLICE_BETAS), figsize=(4.0 * len(SLICE_BETAS), 4.2))
    for ax, beta in zip(np.atleast_1d(axes), SLICE_BETAS, strict=True):
        X, Y = np.meshgrid(axis, axis)
        x, y = X.ravel(), Y.ravel()
        b = np.full_like(x, beta)
        with np.errstate(all="ignore"):
            h = np.max(np.array(constraint_values()(x, y, b, *params)), axis=0)
        in_k = h <= 0.0
        rho, _, phi = cartesian_to_polar()(x, y, b)
        inside = np.array(
            [
                bool(k) and inner.contains(float(r), float(p))
                for k, r, p in zip(in_k, rho, phi, strict=True)
            ]
        )
        rest = np.flatnonzero(in_k & ~inside)
        states = np.stack([x[rest], y[rest], b[rest]], axis=1)
        found = find_witness(scenario, states, budget=WITNESS_BUDGET) if rest.size else []
        outside = np.zeros_like(in_k)
        outside[rest[[w is not None for w in found]]] = True
        unknown = in_k & ~inside & ~outside
        for mask, colour, label in (
            (inside, "tab:green", "inside (proved)"),
            (unknown, "0.6", "unknown"),
            (outside, "tab:red", "outside (replayed witness)"),
        ):
            ax.scatter(x[mask], y[mask], s=6, c=colour, marker="s", lw=0, label=label)
        FX, FY = np.meshgrid(fine, fine)
        with np.errstate(all="ignore"):
            FH = np.max(
                np.array(constraint_values()(FX, FY, np.full_like(FX, beta), *params)), axis=0
            )
        ax.contour(FX, FY, FH, levels=[0.0], colors="k", linewidths=0.8)
        ax.plot([0], [0], "k^", ms=6)
        ax.set_aspect("equal")
        ax.set_title(f"beta = {math.degrees(beta):.0f} deg")
        ax.set_xlabel("x [m] (leader frame)")
        ax.set_ylabel("y [m]")
    np.atleast_1d(axes)[0].legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    buffer = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": SVG_SALT}):
        metadata = {"Date": None} if fmt == "svg" else {"Software": None}
        fig.savefig(buffer, format=fmt, dpi=100, metadata=metadata)
    plt.close(fig)
    return buffer.getvalue()
