"""The convoy part of a mission report (issue 14): Fig. 6 with N robots, every link's
constraints over the replay, and the per-link tables (text and Markdown).

Drawn from :class:`viscert.mission.convoy_plan.ConvoyPlan`; nothing here proves anything.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from viscert.mission.convoy_plan import ConvoyPlan
from viscert.mission.plan import MissionPlan
from viscert.models.cellmap import CellMap
from viscert.models.numeric import constraint_values, leader_frame, scenario_vector
from viscert.report.figures import CONTOUR_STEP, _pyplot, _save

PATHS_STEM = "convoy_paths"
CONSTRAINTS_STEM = "convoy_constraints"
#: Every how many tube steps a robot's proved world box is outlined in Fig. 6.
TUBE_BOX_EVERY = 25
Table = tuple[tuple[str, ...], list[tuple[str, ...]]]


def _f(value: float | None, digits: int = 4) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def link_table(convoy: ConvoyPlan) -> Table:
    """One row per link and cell: leader box, verdict, margin, bounds handed down."""
    head = ("link", "cell", "gains k1, k2", "leader |u|, |w|", "verdict", "margin", "hands down")
    rows = []
    for link in convoy.links:
        gains = "-" if link.gains is None else f"{link.gains.k1:.4g}, {link.gains.k2:.4g}"
        for c in link.cells:
            box = "-" if c.leader is None else f"{c.leader.u_LM:.4g}, {c.leader.w_LM:.4g}"
            margin = None if c.certificate is None else c.certificate.margin
            down = c.handed_down
            given = (
                "-"
                if down is None or not down.proved
                else f"u in [{_f(down.u_min)}, {_f(down.u_max)}], |w| <= {_f(down.w_max)}"
            )
            face = c.face()
            verdict = c.verdict.value + ("" if face is None else f" ({face})")
            rows.append((str(link.index), c.name, gains, box, verdict, _f(margin), given))
    return head, rows


def turn_table(convoy: ConvoyPlan) -> Table:
    """One row per corner and follower: the trailer-model interval of R_L."""
    head = ("turn", "follower", "r_d equivalent", "Y", "R_L min", "R_L max", "R_L")
    rows = []
    for t in convoy.turns:
        for i, iv in enumerate(t.intervals, start=1):
            rows.append(
                (
                    str(t.index),
                    str(i),
                    _f(iv.geometry.rd),
                    _f(iv.geometry.offset),
                    _f(iv.R_L_min),
                    _f(iv.R_L_max),
                    _f(t.R_L),
                )
            )
    return head, rows


def summary_lines(convoy: ConvoyPlan) -> list[str]:
    """The convoy's verdict and replay, one fact a line."""
    lines = [f"convoy of {convoy.followers} followers: {convoy.verdict.value.upper()}"]
    rep = convoy.replay
    if rep is not None:
        lines.append(
            "convoy replay: max h_k per link "
            + ", ".join(_f(v) for v in rep.max_h)
            + "; closest pair "
            + min(
                (f"{_f(d)} m (robots {i}, {j})" for i, j, d in rep.separation),
                key=lambda s: float(s.split(" ")[0]),
            )
        )
        lines += [f"convoy replay: {p}" for p in rep.problems]
    tubes = convoy.tubes
    if tubes is not None:
        lines.append(f"convoy tubes: {tubes.verdict.value}: {tubes.reason}")
    return lines


def link_constraints(plan: MissionPlan, cellmap: CellMap) -> list[np.ndarray]:
    """max(h1, h2, h3) of every link at every replay sample (the constraints depend on the
    sensor and r_0 only, the same for every link)."""
    convoy = plan.convoy
    if convoy is None or convoy.replay is None:
        return []
    vec = scenario_vector(cellmap.scenario)
    frame, h = leader_frame(), constraint_values()
    out = []
    poses = convoy.replay.poses
    for a, b in itertools.pairwise(poses):
        x, y, beta = frame(*a.T, *b.T)
        beta = np.remainder(beta + np.pi, 2 * np.pi) - np.pi
        out.append(np.max(np.stack(h(x, y, beta, *vec)), axis=0))
    return out


def convoy_figures(plan: MissionPlan, cellmap: CellMap, out_dir: Path) -> list[Path]:
    """Fig. 6 with every robot's path, and every link's max h_k over time."""
    convoy = plan.convoy
    if convoy is None or convoy.replay is None:
        return []
    rep = convoy.replay
    plt = _pyplot()
    from matplotlib.patches import Rectangle

    fig, ax = plt.subplots(figsize=(7, 7))
    ws = cellmap.workspace
    for cell in cellmap.cells:
        ax.add_patch(
            Rectangle(
                (cell.x_min, cell.y_min),
                cell.x_max - cell.x_min,
                cell.y_max - cell.y_min,
                facecolor="white",
                edgecolor="0.3",
            )
        )
    ax.set_facecolor("0.6")
    gx = np.arange(ws.x_min, ws.x_max + CONTOUR_STEP, CONTOUR_STEP)
    gy = np.arange(ws.y_min, ws.y_max + CONTOUR_STEP, CONTOUR_STEP)
    xx, yy = np.meshgrid(gx, gy)
    inflated = cellmap.clearance(xx, yy)
    ax.contourf(xx, yy, inflated, levels=[-cellmap.r_0, 0.0], colors=["0.85"], zorder=1.5)
    colors = [plt.get_cmap("tab10")(i % 10) for i in range(len(rep.poses))]
    boxes = () if convoy.tubes is None else convoy.tubes.boxes
    for (lo, hi), color in zip(boxes, colors, strict=False):  # the proved boxes, thinned
        for n in range(0, len(lo), TUBE_BOX_EVERY):
            w, h = hi[n, 0] - lo[n, 0], hi[n, 1] - lo[n, 1]
            box = Rectangle((lo[n, 0], lo[n, 1]), w, h, fill=False, edgecolor=color, lw=0.4)
            ax.add_patch(box)
    for i, (pose, color) in enumerate(zip(rep.poses, colors, strict=True)):
        label = "leader L" if i == 0 else f"follower F{i}"
        ax.plot(pose[:, 0], pose[:, 1], color=color, label=label, zorder=3)
        ax.plot(*pose[0, :2], "o", color=color, zorder=4)
    ax.set_xlim(ws.x_min, ws.x_max)
    ax.set_ylim(ws.y_min, ws.y_max)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        f"{cellmap.name}: the paths of all {len(rep.poses)} robots (Fig. 6);"
        " light grey = walls inflated by r_0" + ("; outlines = proved boxes" if boxes else "")
    )
    ax.legend(loc="lower left", fontsize=8)
    written = _save(fig, out_dir, PATHS_STEM)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for i, (hk, color) in enumerate(zip(link_constraints(plan, cellmap), colors[1:], strict=True)):
        ahead = "L" if i == 0 else f"F{i}"
        ax.plot(rep.t, hk, color=color, label=f"link {i + 1}: max h_k (F{i + 1} sees {ahead})")
    ax.axhline(0.0, color="k", linewidth=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max(h1, h2, h3)")
    ax.set_title("constraints of every link over the replay (<= 0: in view, no contact)")
    ax.legend(fontsize=8)
    written += _save(fig, out_dir, CONSTRAINTS_STEM)
    plt.close(fig)
    return written
