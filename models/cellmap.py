"""Corridor maps of Section IV: rectangular free cells, the leader's cell sequence, start poses.

Conventions (decided here; the README quotes ``models/data/default_map.toml``):

* **Cells are the physical free space.** The walls are the complement of the union of the
  (closed) cells. A robot is a disc of radius r_0, so its centre is collision-free iff its
  distance to the walls is >= r_0: the walls are inflated *round* by r_0 (the exact Minkowski
  sum, which is also the model of :mod:`viscert.models.turning`, whose ``width`` is a cell width
  minus
  2 r_0). :meth:`CellMap.clearance` is that distance minus r_0 (>= 0 is safe).
* **Line of sight** is blocked iff the segment F-L leaves the union of the *un-inflated* cells:
  the inflated margin hinders motion, not sight (Section IV, Fig. 4).
* **Units are in the key names** of the TOML format; the reader is :mod:`viscert.models.map_format`,
  whose public names (:func:`parse_map`, :func:`load_map`, :func:`default_map`,
  :func:`default_map_text`, ``UNITS``, ``SCENARIO_KEYS``) are re-exported here, lazily.
* **Exit faces.** Cell k of the sequence exits through the face it shares with cell k+1; the
  last cell exits through its side ``plan.goal_side``, and the mission ends when L is within
  ``plan.goal_stop_m`` of that face's midpoint (so the end wall is never touched).

Every check of :func:`check_map` raises :class:`viscert.models.errors.ParameterError` with the field
path, e.g. ``cells[1].x_min_m: got 3.0, expected ...``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, cached_property

import numpy as np
from numpy.typing import NDArray
from viscert.models.errors import ParameterError
from viscert.models.parameters import Scenario

FloatArray = NDArray[np.float64]

#: Lengths below this [m] count as zero (shared faces, overlaps, touching cells).
GEOMETRY_TOL = 1e-9
#: The four sides of a cell and their outward unit normals.
SIDE_NORMALS: dict[str, tuple[float, float]] = {
    "east": (1.0, 0.0),
    "west": (-1.0, 0.0),
    "north": (0.0, 1.0),
    "south": (0.0, -1.0),
}


@dataclass(frozen=True)
class Pose:
    """A unicycle pose (1): position [m] and heading ``theta`` [rad] in the map frame."""

    x: float
    y: float
    theta: float


@dataclass(frozen=True)
class Face:
    """A segment of a cell side with the unit ``normal`` pointing out of the cell it exits."""

    start: tuple[float, float]
    end: tuple[float, float]
    normal: tuple[float, float]

    @property
    def midpoint(self) -> tuple[float, float]:
        return (0.5 * (self.start[0] + self.end[0]), 0.5 * (self.start[1] + self.end[1]))

    @property
    def width(self) -> float:
        return math.dist(self.start, self.end)


@dataclass(frozen=True)
class Cell:
    """An axis-aligned free rectangle [x_min, x_max] x [y_min, y_max] [m]."""

    name: str
    x_min: float
    x_max: float
    y_min: float
    y_max: float

    @property
    def corners(self) -> tuple[tuple[float, float], ...]:
        """Counter-clockwise from (x_min, y_min)."""
        return (
            (self.x_min, self.y_min),
            (self.x_max, self.y_min),
            (self.x_max, self.y_max),
            (self.x_min, self.y_max),
        )

    def side(self, name: str) -> Face:
        """The whole side ``name`` (east, west, north, south) as a face."""
        x0, x1, y0, y1 = self.x_min, self.x_max, self.y_min, self.y_max
        ends = {
            "east": ((x1, y0), (x1, y1)),
            "west": ((x0, y0), (x0, y1)),
            "north": ((x0, y1), (x1, y1)),
            "south": ((x0, y0), (x1, y0)),
        }
        if name not in ends:
            raise ParameterError("side", name, f"one of {', '.join(SIDE_NORMALS)}")
        return Face(*ends[name], SIDE_NORMALS[name])

    def contains(self, x: FloatArray | float, y: FloatArray | float) -> NDArray[np.bool_]:
        """Closed membership test, vectorised."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        return (self.x_min <= x) & (x <= self.x_max) & (self.y_min <= y) & (y <= self.y_max)

    def overlap_area(self, other: Cell) -> float:
        dx = min(self.x_max, other.x_max) - max(self.x_min, other.x_min)
        dy = min(self.y_max, other.y_max) - max(self.y_min, other.y_min)
        return max(dx, 0.0) * max(dy, 0.0)


def shared_face(a: Cell, b: Cell) -> Face | None:
    """The face through which ``a`` is left into ``b``: their common boundary segment.

    None when the closures meet in a point or not at all. The normal points from a into b.
    """
    for side in SIDE_NORMALS:
        face = a.side(side)
        opposite = {"east": b.x_min, "west": b.x_max, "north": b.y_min, "south": b.y_max}[side]
        line = face.start[0] if side in ("east", "west") else face.start[1]
        if abs(line - opposite) > GEOMETRY_TOL:
            continue
        if side in ("east", "west"):
            lo, hi = max(a.y_min, b.y_min), min(a.y_max, b.y_max)
            ends = ((line, lo), (line, hi))
        else:
            lo, hi = max(a.x_min, b.x_min), min(a.x_max, b.x_max)
            ends = ((lo, line), (hi, line))
        if hi - lo > GEOMETRY_TOL:
            return Face(*ends, SIDE_NORMALS[side])
    return None


@dataclass(frozen=True)
class CellMap:
    """A validated corridor map; build it with :func:`parse_map` or :func:`load_map`."""

    name: str
    workspace: Cell
    cells: tuple[Cell, ...]
    #: Indices into ``cells``: the leader's cell sequence.
    sequence: tuple[int, ...]
    goal_side: str
    goal_stop: float
    start_leader: Pose
    start_follower: Pose
    scenario: Scenario
    #: Leader cruise speed u_L = const <= u_LM (17a) [m/s] and heading gain k_L (17b) [1/s].
    u_L: float
    k_L: float
    #: Optional actuator limits of F, |u_F| <= u_FM [m/s], |w_F| <= w_FM [rad/s].
    u_FM: float | None = None
    w_FM: float | None = None
    #: Optional stated bound Y [m] on F's lateral offset |y_F| in L's frame when L starts a
    #: corner turn (``plan.follower_offset_m``): an assumption the plan is certified under.
    follower_offset: float | None = None
    #: Start poses of the followers behind F1 in a convoy (``[[convoy.start]]``): follower i+2
    #: is entry i and follows follower i+1. Empty: today's two-robot mission.
    convoy_starts: tuple[Pose, ...] = ()
    #: Actuator limits (u_FM, w_FM) of followers 2..N (``[convoy] u_FM_mps``,
    #: ``w_FM_radps``); empty: every follower has F1's limits ``u_FM``, ``w_FM``.
    convoy_limits: tuple[tuple[float | None, float | None], ...] = ()

    def follower_limits(self, follower: int) -> tuple[float | None, float | None]:
        """(u_FM, w_FM) of follower ``follower`` (1: F1, the ``[follower]`` limits)."""
        if follower == 1 or not self.convoy_limits:
            return self.u_FM, self.w_FM
        return self.convoy_limits[follower - 2]

    @property
    def followers(self) -> int:
        """Number of followers (``[convoy] followers``; 1 without a convoy)."""
        return 1 + len(self.convoy_starts)

    @property
    def start_poses(self) -> tuple[Pose, ...]:
        """Every robot's start pose, the leader first, then F1, F2, ..."""
        return (self.start_leader, self.start_follower, *self.convoy_starts)

    @property
    def r_0(self) -> float:
        return self.scenario.formation.r_0

    @property
    def plan_cells(self) -> tuple[Cell, ...]:
        return tuple(self.cells[i] for i in self.sequence)

    def exit_face(self, k: int) -> Face:
        """Exit face of the k-th cell of the sequence: shared with the next, or the goal side."""
        plan = self.plan_cells
        if k == len(plan) - 1:
            return plan[k].side(self.goal_side)
        face = shared_face(plan[k], plan[k + 1])
        if face is None:  # parse_map rejects this; a hand-built map may not
            raise ParameterError(f"plan.sequence[{k + 1}]", plan[k + 1].name, "a neighbour")
        return face

    @cached_property
    def walls(self) -> FloatArray:
        """Boundary segments of the union of cells, shape (m, 4): x0, y0, x1, y1."""
        segments: list[tuple[float, float, float, float]] = []
        for cell in self.cells:
            for side in SIDE_NORMALS:
                segments.extend(_uncovered(cell, side, self.cells))
        return np.array(segments, dtype=float).reshape(-1, 4)

    def wall_distance(self, x: FloatArray | float, y: FloatArray | float) -> FloatArray:
        """Signed distance to the walls: > 0 inside the union of cells, < 0 in a wall."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        walls = self.walls
        inside = np.zeros(x.shape, dtype=bool)
        outside = np.full(x.shape, np.inf)
        for cell in self.cells:
            inside |= cell.contains(x, y)
            dx = np.maximum.reduce([cell.x_min - x, x - cell.x_max, np.zeros_like(x)])
            dy = np.maximum.reduce([cell.y_min - y, y - cell.y_max, np.zeros_like(y)])
            outside = np.minimum(outside, np.hypot(dx, dy))
        px, py = x[..., None], y[..., None]
        x0, y0, x1, y1 = walls.T
        ex, ey = x1 - x0, y1 - y0
        s = np.clip(((px - x0) * ex + (py - y0) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        to_wall = np.hypot(px - x0 - s * ex, py - y0 - s * ey).min(axis=-1)
        return np.where(inside, to_wall, -outside)

    def clearance(self, x: FloatArray | float, y: FloatArray | float) -> FloatArray:
        """Distance of a robot centre to the walls inflated by r_0; >= 0 is collision-free."""
        return self.wall_distance(x, y) - self.r_0

    def line_of_sight_blocked(
        self,
        ax: FloatArray | float,
        ay: FloatArray | float,
        bx: FloatArray | float,
        by: FloatArray | float,
    ) -> NDArray[np.bool_]:
        """True where the segment a-b leaves the union of the un-inflated cells (vectorised).

        Exact: each closed cell clips the segment to a parameter interval (Liang-Barsky), and
        the segment is clear iff those intervals cover [0, 1].
        """
        ax, ay, bx, by = np.broadcast_arrays(
            *(np.asarray(v, dtype=float) for v in (ax, ay, bx, by))
        )
        intervals = [_clip(cell, ax, ay, bx - ax, by - ay) for cell in self.cells]
        reach = np.zeros(ax.shape)
        for _ in intervals:  # n passes reach the end of any chain of n intervals
            for lo, hi in intervals:
                extend = (lo <= reach + GEOMETRY_TOL) & (hi > reach)
                reach = np.where(extend, hi, reach)
        return reach < 1.0 - GEOMETRY_TOL


def _uncovered(
    cell: Cell, side: str, cells: tuple[Cell, ...]
) -> list[tuple[float, float, float, float]]:
    """Pieces of a cell side not shared with a neighbour: walls of the union."""
    face = cell.side(side)
    vertical = side in ("east", "west")
    lo, hi = (cell.y_min, cell.y_max) if vertical else (cell.x_min, cell.x_max)
    covered = sorted(
        (f.start[1], f.end[1]) if vertical else (f.start[0], f.end[0])
        for other in cells
        if other is not cell
        and (f := shared_face(cell, other)) is not None
        and f.normal == SIDE_NORMALS[side]
    )
    pieces, cursor = [], lo
    for c_lo, c_hi in covered:
        if c_lo > cursor + GEOMETRY_TOL:
            pieces.append((cursor, c_lo))
        cursor = max(cursor, c_hi)
    if hi > cursor + GEOMETRY_TOL:
        pieces.append((cursor, hi))
    line = face.start[0] if vertical else face.start[1]
    return [(line, a, line, b) if vertical else (a, line, b, line) for a, b in pieces]


def _clip(
    cell: Cell, ax: FloatArray, ay: FloatArray, dx: FloatArray, dy: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Liang-Barsky: the parameter interval [lo, hi] of a + t d inside the closed cell."""
    lo, hi = np.zeros(ax.shape), np.ones(ax.shape)
    for p, q in (
        (-dx, ax - cell.x_min),
        (dx, cell.x_max - ax),
        (-dy, ay - cell.y_min),
        (dy, cell.y_max - ay),
    ):
        parallel = np.abs(p) < GEOMETRY_TOL
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
        hi = np.where(parallel & (q < -GEOMETRY_TOL), -np.inf, hi)
        lo = np.where(~parallel & (p < 0), np.maximum(lo, r), lo)
        hi = np.where(~parallel & (p > 0), np.minimum(hi, r), hi)
    empty = hi < lo
    return np.where(empty, np.inf, lo), np.where(empty, -np.inf, hi)


def _check_cells(m: CellMap) -> None:
    """Each cell a proper rectangle in the workspace, names unique, no two overlapping."""
    ws = m.workspace
    # Every check is written so that NaN fails it (``not ok``): NaN passes no comparison.
    if not (ws.x_min < ws.x_max and ws.y_min < ws.y_max):
        raise ParameterError("workspace", ws.corners[::2], "x_min_m < x_max_m, y_min_m < y_max_m")
    for i, c in enumerate(m.cells):
        for lo, hi, axis in ((c.x_min, c.x_max, "x"), (c.y_min, c.y_max, "y")):
            if not hi > lo + GEOMETRY_TOL:
                raise ParameterError(f"cells[{i}].{axis}_max_m", hi, f"> {axis}_min_m = {lo:g}")
        for key, value, ok in (
            ("x_min_m", c.x_min, c.x_min >= ws.x_min),
            ("x_max_m", c.x_max, c.x_max <= ws.x_max),
            ("y_min_m", c.y_min, c.y_min >= ws.y_min),
            ("y_max_m", c.y_max, c.y_max <= ws.y_max),
        ):
            if not ok:
                raise ParameterError(f"cells[{i}].{key}", value, f"inside the workspace {key}")
        for j, other in enumerate(m.cells[:i]):
            if other.name == c.name:
                raise ParameterError(f"cells[{i}].name", c.name, "a name no other cell has")
            area = c.overlap_area(other)
            if not area <= GEOMETRY_TOL**2:
                raise ParameterError(
                    f"cells[{i}]",
                    c.name,
                    f"no overlap with cells[{j}] '{other.name}' ({area:g} m^2)",
                )


def _check_plan(m: CellMap) -> None:
    """Sequence of distinct neighbours, passable exit faces, inward dipolar fields (17)."""
    plan = m.plan_cells
    for k, i in enumerate(m.sequence):
        if i in m.sequence[:k]:
            raise ParameterError(f"plan.sequence[{k}]", plan[k].name, "each cell at most once")
        if k + 1 < len(plan) and shared_face(plan[k], plan[k + 1]) is None:
            raise ParameterError(
                f"plan.sequence[{k + 1}]",
                plan[k + 1].name,
                f"a cell sharing a face with '{plan[k].name}'",
            )
    for k, cell in enumerate(plan):
        face = m.exit_face(k)
        if not face.width > 2.0 * m.r_0:
            raise ParameterError(
                f"plan.sequence[{k}]",
                f"exit face of {face.width:g} m",
                f"wider than 2 r_0 = {2 * m.r_0:g} m (robots must pass)",
            )
        depth, lateral = exit_frame_extent(cell, face)
        # (10) with p the exit normal: F . n = 2 d^2 - b^2 on the back face, so d > |b|/sqrt 2.
        if not depth > lateral / math.sqrt(2.0):
            raise ParameterError(
                f"cells[{m.sequence[k]}]",
                f"depth {depth:g} m",
                f"> {lateral / math.sqrt(2):g} m (lateral extent / sqrt 2), "
                "else the field (17) leaves through the back face",
            )
    if not m.r_0 < m.goal_stop < exit_frame_extent(plan[-1], m.exit_face(len(plan) - 1))[0]:
        raise ParameterError("plan.goal_stop_m", m.goal_stop, f"> r_0 = {m.r_0:g} m, < cell depth")
    if not 0.0 < m.u_L <= m.scenario.leader.u_LM:
        raise ParameterError("plan.u_L_mps", m.u_L, f"in (0, u_LM = {m.scenario.leader.u_LM:g}]")
    if not m.k_L > 0.0:
        raise ParameterError("plan.k_L_per_s", m.k_L, "a number > 0")


def _check_start(m: CellMap) -> None:
    """Both robots in free space, L in the first cell, the start in K with a clear view."""
    from viscert.models.numeric import leader_frame, view_values

    L, F = m.start_leader, m.start_follower
    for who, pose in (("leader", L), ("follower", F)):
        if not m.clearance(pose.x, pose.y) >= 0.0:
            raise ParameterError(
                f"start.{who}",
                (pose.x, pose.y),
                f"a position at least r_0 = {m.r_0:g} m inside the free cells",
            )
    if not m.plan_cells[0].contains(L.x, L.y):
        raise ParameterError("start.leader", (L.x, L.y), f"a position in '{m.plan_cells[0].name}'")
    q = leader_frame()(L.x, L.y, L.theta, F.x, F.y, F.theta)  # (2)
    h1, h2, h3, edges = view_values(m.scenario, *q)
    if edges is None:
        h = {f"h{k + 1}": float(v) for k, v in enumerate((h1, h2, h3))}
        expected = "a start in K (h1, h2, h3 <= 0): L in view"
    else:  # the footprint's polygon test (its edges), not the triangle's
        h = {f"edge{k}": float(v) for k, v in enumerate(edges)} | {"h3": float(h3)}
        expected = "a start in K (L inside the footprint: every edge <= 0 m, h3 <= 0)"
    if not all(v <= 0.0 for v in h.values()):  # NaN fails
        got = ", ".join(f"{k} = {v:.3g}" for k, v in h.items())
        raise ParameterError("start.follower", got, expected)
    if m.line_of_sight_blocked(F.x, F.y, L.x, L.y):
        raise ParameterError("start.follower", (F.x, F.y), "a clear line of sight to L")
    _check_convoy_start(m)


def _check_convoy_start(m: CellMap) -> None:
    """Each convoy follower F_{i+2} (``convoy.start[i]``) in free space, apart from every other
    robot (centres >= 2 r_0 apart), its predecessor in view (in K) with a clear line of sight."""
    from viscert.models.numeric import constraint_values, leader_frame, scenario_vector

    poses = m.start_poses
    for i, pose in enumerate(m.convoy_starts):
        field, me = f"convoy.start[{i}]", i + 2
        if not m.clearance(pose.x, pose.y) >= 0.0:
            raise ParameterError(
                field,
                (pose.x, pose.y),
                f"a position at least r_0 = {m.r_0:g} m inside the free cells",
            )
        for j, other in enumerate(poses[:me]):
            gap = math.hypot(pose.x - other.x, pose.y - other.y)
            if not gap >= 2.0 * m.r_0:
                who = "the leader" if j == 0 else f"follower {j}"
                raise ParameterError(
                    field, f"{gap:.3g} m from {who}", f"robots apart: >= 2 r_0 = {2 * m.r_0:g} m"
                )
        ahead = poses[me - 1]
        q = leader_frame()(ahead.x, ahead.y, ahead.theta, pose.x, pose.y, pose.theta)  # (2)
        h = [float(v) for v in constraint_values()(*q, *scenario_vector(m.scenario))]
        if not all(v <= 0.0 for v in h):
            got = ", ".join(f"h{k + 1} = {v:.3g}" for k, v in enumerate(h))
            raise ParameterError(
                field, got, f"a start in K (h1, h2, h3 <= 0): follower {me - 1} in view"
            )
        if m.line_of_sight_blocked(pose.x, pose.y, ahead.x, ahead.y):
            raise ParameterError(
                field, (pose.x, pose.y), f"a clear line of sight to follower {me - 1}"
            )


@cache
def exit_frame_extent(cell: Cell, face: Face) -> tuple[float, float]:
    """(depth of the cell behind its exit face, largest lateral distance from the midpoint)."""
    (mx, my), (nx, ny) = face.midpoint, face.normal
    along = [(cx - mx) * nx + (cy - my) * ny for cx, cy in cell.corners]
    across = [abs(-(cx - mx) * ny + (cy - my) * nx) for cx, cy in cell.corners]
    return -min(along), max(across)


def check_map(cellmap: CellMap) -> None:
    """Every validation of a map, in the order a reader would fix them."""
    _check_cells(cellmap)
    _check_plan(cellmap)
    _check_start(cellmap)
