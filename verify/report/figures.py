"""Figures of a mission: the paths in the map (the paper's Fig. 6), h_k over time (Fig. 7) and
the follower offset |y_F|: its proved bound along the box tube beside the replay's.

matplotlib is imported inside the functions, with the Agg backend, so importing this module
costs nothing and no display is needed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from viscert.mission.plan import MissionPlan
from viscert.mission.simulation import MissionTrace
from viscert.models.cellmap import CellMap
from viscert.models.parameters import Scenario

#: Cones of view drawn along the follower's path in Fig. 6.
CONES = 6
#: Grid step [m] of the inflated-wall contour.
CONTOUR_STEP = 0.02
FORMATS = ("png", "svg")
#: Salt of the element ids matplotlib writes into an SVG (its default is a random uuid4).
SVG_SALT = "viscert"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: object, out_dir: Path, stem: str) -> list[Path]:
    from matplotlib import rc_context

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in FORMATS:
        path = out_dir / f"{stem}.{fmt}"
        # no date in the SVG, so the same trace gives the same bytes (as
        # viscert.report.region_figure)
        metadata = {"Date": None} if fmt == "svg" else None
        with rc_context({"svg.hashsalt": SVG_SALT}):  # fixed ids in the SVG, not uuid4
            fig.savefig(path, dpi=150, bbox_inches="tight", metadata=metadata)  # type: ignore[attr-defined]
        paths.append(path)
    return paths


def plot_paths(
    trace: MissionTrace,
    cellmap: CellMap,
    scenario: Scenario,
    out_dir: str | Path,
    *,
    stem: str = "mission_paths",
) -> list[Path]:
    """Fig. 6: cells, walls inflated by r_0, both paths and a few cones of view of F."""
    plt = _pyplot()
    from matplotlib.patches import Polygon, Rectangle

    ws = cellmap.workspace
    fig, ax = plt.subplots(figsize=(7, 7 * (ws.y_max - ws.y_min) / (ws.x_max - ws.x_min) + 0.5))
    ax.add_patch(
        Rectangle(
            (ws.x_min, ws.y_min), ws.x_max - ws.x_min, ws.y_max - ws.y_min, color="0.35", zorder=0
        )
    )
    for cell in cellmap.cells:
        ax.add_patch(
            Rectangle(
                (cell.x_min, cell.y_min),
                cell.x_max - cell.x_min,
                cell.y_max - cell.y_min,
                facecolor="white",
                edgecolor="0.7",
                linestyle=":",
                zorder=1,
            )
        )
        ax.text(
            (cell.x_min + cell.x_max) / 2,
            cell.y_max - 0.3,
            cell.name,
            ha="center",
            va="top",
            fontsize=8,
            color="0.5",
        )
    gx = np.arange(ws.x_min, ws.x_max + CONTOUR_STEP, CONTOUR_STEP)
    gy = np.arange(ws.y_min, ws.y_max + CONTOUR_STEP, CONTOUR_STEP)
    xx, yy = np.meshgrid(gx, gy)
    clearance = cellmap.clearance(xx, yy)
    ax.contourf(xx, yy, clearance, levels=[-cellmap.r_0, 0.0], colors=["0.8"], zorder=1.5)
    sensor = scenario.sensor
    for i in np.linspace(0, len(trace.t) - 1, CONES).astype(int):
        xf, yf, th = trace.follower[i]
        if scenario.footprint is None:
            tip = [
                (xf + sensor.L_s * math.cos(th + a), yf + sensor.L_s * math.sin(th + a))
                for a in (sensor.alpha, -sensor.alpha)
            ]
            outline = [(xf, yf), *tip]
        else:  # the footprint's polygon, from F's camera frame to the map's
            c, s = math.cos(th), math.sin(th)
            outline = [
                (xf + c * u - s * v, yf + s * u + c * v) for u, v in scenario.footprint.vertices
            ]
        ax.add_patch(
            Polygon(
                outline,
                closed=True,
                facecolor="tab:green",
                alpha=0.12,
                edgecolor="tab:green",
                zorder=2,
            )
        )
    ax.plot(trace.leader[:, 0], trace.leader[:, 1], color="tab:blue", label="leader L", zorder=3)
    ax.plot(
        trace.follower[:, 0], trace.follower[:, 1], color="tab:red", label="follower F", zorder=3
    )
    for pose, color in ((trace.leader[0], "tab:blue"), (trace.follower[0], "tab:red")):
        ax.plot(*pose[:2], "o", color=color, zorder=4)
    for k in range(len(cellmap.sequence)):
        mx, my = cellmap.exit_face(k).midpoint
        ax.plot(mx, my, "x", color="k", zorder=4)
    ax.set_xlim(ws.x_min, ws.x_max)
    ax.set_ylim(ws.y_min, ws.y_max)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{cellmap.name}: paths (Fig. 6); light grey = walls inflated by r_0")
    ax.legend(loc="lower left", fontsize=8)
    paths = _save(fig, Path(out_dir), stem)
    plt.close(fig)
    return paths


def plot_constraints(
    trace: MissionTrace, out_dir: str | Path, *, stem: str = "mission_constraints"
) -> list[Path]:
    """Fig. 7: the visibility constraints h1, h2 over time (<= 0: L in view); with a camera
    footprint, every edge's metres outside its line instead (<= 0 for all: L in the polygon)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    if trace.edge_h is None:
        ax.plot(trace.t, trace.h1, label="h1 = |phi| - alpha")
        ax.plot(trace.t, trace.h2, label="h2 = r - L_s cos(alpha)/cos(phi)")
    else:
        for k in range(trace.edge_h.shape[1]):
            ax.plot(trace.t, trace.edge_h[:, k], label=f"edge {k}: m outside its line")
    ax.axhline(0.0, color="k", linewidth=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("h_k")
    ax.set_title("Visibility constraints (Fig. 7)")
    ax.legend(fontsize=8)
    paths = _save(fig, Path(out_dir), stem)
    plt.close(fig)
    return paths


def plot_offset(plan: MissionPlan, out_dir: str | Path, *, stem: str) -> list[Path]:
    """The proved bound of |y_F| along the box tube, the replay's |y_F| and each corner's Y."""
    from viscert.models.numeric import leader_frame

    tube = plan.offset_tube
    if tube is None:
        return []
    plt = _pyplot()
    tr = plan.trace
    _, y_f, _ = leader_frame()(*tr.leader.T, *tr.follower.T)  # (2)
    bounds = (tube.lateral_bound(t, t) for t in tube.t)
    bound = [math.nan if b is None else b for b in bounds]  # a gap, as matplotlib draws None
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(tube.t, bound, label="proved bound of |y_F| (box tube)")
    ax.plot(tr.t, np.abs(y_f), label="replay |y_F|")
    for t in plan.turns:
        ax.axhline(t.interval.geometry.offset, color="k", linestyle=":", linewidth=0.8)
        ax.annotate(
            f"Y used at turn {t.index}: {t.interval.geometry.offset:.3g} m ({t.offset_source})",
            (tube.t[0], t.interval.geometry.offset),
            fontsize=7,
            va="bottom",
        )
    ax.axvline(tube.t[-1], color="grey", linewidth=0.8, label="end of the tube: last corner's t*")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|y_F| [m] (F's offset in L's frame)")
    ax.set_title("Follower offset: proved tube up to the last corner, and the replay")
    ax.legend(fontsize=8, loc="upper right")
    paths = _save(fig, Path(out_dir), stem)
    plt.close(fig)
    return paths


def mission_figures(
    trace: MissionTrace, cellmap: CellMap, scenario: Scenario, out_dir: str | Path
) -> list[Path]:
    """Both figures, PNG and SVG; returns the paths written."""
    return [*plot_paths(trace, cellmap, scenario, out_dir), *plot_constraints(trace, out_dir)]
