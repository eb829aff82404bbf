"""Proved safety of the whole mission from the leader's and the follower's box tubes.

The per-cell certificates prove that K is invariant for each cell's leader bounds, and the
turn intervals are sound for the paper's trailer model. This module checks the actual closed
loop instead, with no idealisation: the leader tube (:mod:`viscert.mission.leader_tube`) gives boxes
of L's global pose over time, the follower tube (:mod:`viscert.mission.follower_tube`) boxes of F's
polar state in L's frame over time; for every follower step and every leader piece that may
be active during it, F's global box is L's position plus
:func:`viscert.models.kinematics.follower_offset_global` (the inverse of (2)) in interval
arithmetic.
Then, with the 1-Lipschitz distance to the walls d (exact for a point; d >= d(centre) -
radius on a box):

* wall clearance: d - r_0 >= 0 over every box of L and of F;
* line of sight: every segment between a point of F's box and one of L's lies within
  max(radius_F, radius_L) of the segment between the centres, which is checked at points
  spaced at most ``SIGHT_SPACING`` apart: d(q) > max radius + spacing / 2;
* separation and view: h1, h2, h3 (:func:`viscert.models.visibility.polar_constraints`) <= 0 over
  every follower box (interval arithmetic); with a camera footprint, every edge's metres
  outside its line (:func:`viscert.models.footprint_faces.polar_edges`, L inside the polygon)
  and h3 instead of the triangle's h1, h2.

The check covers the mission up to the latest possible goal time; it needs both tubes to
cover it. Anything unproved is reported as such (UNKNOWN), never as a collision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from viscert.arithmetic.interval import Interval, NumpyIntervals, scalar_interval
from viscert.arithmetic.interval_codegen import Program, compile_program, run
from viscert.invariance.certificate import Verdict
from viscert.mission.follower_tube import Reach
from viscert.mission.leader_tube import LeaderTube
from viscert.models import symbols as s
from viscert.models.cellmap import CellMap
from viscert.models.footprint import Footprint
from viscert.models.footprint_faces import polar_edges
from viscert.models.kinematics import follower_offset_global
from viscert.models.numeric import scenario_vector
from viscert.models.parameters import Scenario
from viscert.models.visibility import Constraint, polar_constraints

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Slack [m] for the rounding of the distance to the walls (a few ulps of the map's size).
WALL_SLACK = 1e-9
#: Relative widening of a box's half-diagonal (np.hypot of the half-widths: a few ulps of
#: error, ~1e-15): the 1-Lipschitz lower bound d(centre) - radius needs radius from above.
RADIUS_RTOL = 1e-12
#: Largest spacing [m] of the points checked along the segment between box centres.
SIGHT_SPACING = 0.02
#: Leader-follower pairs whose sight segments are sampled at a time (memory, not accuracy).
SIGHT_CHUNK = 128


@dataclass(frozen=True)
class ClearanceProof:
    """Lower bounds over the whole mission (m; >= 0 is safe) and h_max (<= 0 is safe)."""

    verdict: Verdict
    leader_clearance: float
    follower_clearance: float
    sight_clearance: float
    h_max: float
    until: float
    reason: str

    def to_json(self) -> dict[str, Any]:
        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return {
            "verdict": self.verdict.value,
            "leader_clearance": num(self.leader_clearance),
            "follower_clearance": num(self.follower_clearance),
            "sight_clearance": num(self.sight_clearance),
            "h_max": num(self.h_max),
            "until": num(self.until),
            "reason": self.reason,
        }


@cache
def _follower_program() -> Program:
    """F's global position (x_L, y_L) + R(theta_L) (x, y) as f(x_L, y_L, theta_L, rho, theta)."""
    x_L, y_L, theta_L = sp.symbols("x_L y_L theta_L", real=True)
    offset = follower_offset_global(theta_L)
    return compile_program([x_L + offset[0], y_L + offset[1]], (x_L, y_L, theta_L, s.rho, s.theta))


@cache
def _constraint_program(footprint: Footprint | None) -> Program:
    """The view and contact constraints over boxes of the polar state: (9) and h3 for the
    paper's triangle, the footprint's edges and h3 for a footprint."""
    h = polar_constraints()
    if footprint is None:
        exprs = [h[c] for c in (Constraint.H1, Constraint.H2, Constraint.H3)]
    else:
        exprs = [*polar_edges(footprint), h[Constraint.H3]]
    return compile_program(exprs, (*s.POLAR_STATE, *s.SCENARIO))


def _lower_distance(cellmap: CellMap, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Lower bounds of the distance to the walls over boxes [lo, hi] of (x, y) (rows)."""
    centre = 0.5 * (lo + hi)
    radius = np.hypot(
        np.maximum(hi[:, 0] - centre[:, 0], centre[:, 0] - lo[:, 0]),
        np.maximum(hi[:, 1] - centre[:, 1], centre[:, 1] - lo[:, 1]),
    )
    return (
        cellmap.wall_distance(centre[:, 0], centre[:, 1]) - radius * (1 + RADIUS_RTOL) - WALL_SLACK
    )


def _unknown(reason: str, until: float = 0.0) -> ClearanceProof:
    nan = math.nan
    return ClearanceProof(Verdict.UNKNOWN, nan, nan, nan, nan, until, reason)


def _pairs(leader: FloatArray, t: FloatArray) -> tuple[IntArray, IntArray]:
    """(follower step, leader piece) index pairs whose time ranges meet."""
    steps, pieces = [], []
    for n in range(len(t) - 1):
        active = np.flatnonzero((leader[:, 0] <= t[n + 1]) & (leader[:, 1] >= t[n]))
        steps.append(np.full(active.size, n))
        pieces.append(active)
    return np.concatenate(steps), np.concatenate(pieces)


def prove_clearance(
    cellmap: CellMap, scenario: Scenario, leader: LeaderTube, follower: Reach | None
) -> ClearanceProof:
    """Walls, line of sight, separation and view over the whole mission (module docstring)."""
    if leader.failure is not None or not leader.spans:
        return _unknown(f"no leader tube: {leader.failure}")
    if follower is None:
        return _unknown("no follower tube")
    end = leader.spans[-1].end[1]  # the latest time the leader can reach its goal
    if follower.t[-1] < end:
        return _unknown(f"the follower tube ends at {follower.t[-1]:.3f} s: {follower.failure}")
    pieces = np.concatenate([span.pose_boxes() for span in leader.spans])
    keep = follower.t <= end
    keep[np.argmax(follower.t >= end)] = True  # the step reaching the end
    t, lo, hi = follower.t[keep], follower.lo[keep], follower.hi[keep]
    f_lo, f_hi = np.minimum(lo[:-1], lo[1:]), np.maximum(hi[:-1], hi[1:])  # step hulls
    step, piece = _pairs(pieces, t)
    if np.any(np.bincount(step, minlength=len(t) - 1) == 0):
        return _unknown("a follower step has no leader piece (tube gap)", float(t[-1]))
    # F's global box per pair (viscert.models.kinematics.follower_offset_global).
    p = pieces[piece]
    leader_pose = [Interval(p[:, j], p[:, j + 3]) for j in (2, 3, 4)]
    polar = [Interval(f_lo[step, j], f_hi[step, j]) for j in (0, 1)]
    (fx, fy), _ = run(_follower_program(), NumpyIntervals, [*leader_pose, *polar])
    follower_lo, follower_hi = np.column_stack([fx.lo, fy.lo]), np.column_stack([fx.hi, fy.hi])
    r_0 = cellmap.r_0
    leader_d = _lower_distance(cellmap, pieces[:, [2, 3]], pieces[:, [5, 6]])
    follower_d = _lower_distance(cellmap, follower_lo, follower_hi)
    sight = _sight_clearance(
        cellmap, pieces[piece][:, [2, 3]], pieces[piece][:, [5, 6]], follower_lo, follower_hi
    )
    consts = [scalar_interval(np.float64(c), np.float64(c)) for c in scenario_vector(scenario)]
    state = [Interval(f_lo[:, j], f_hi[:, j]) for j in range(3)]
    h, _ = run(_constraint_program(scenario.footprint), NumpyIntervals, [*state, *consts])
    h_max = float(max(float(np.max(v.hi)) for v in h))
    result = (
        float(leader_d.min() - r_0),
        float(follower_d.min() - r_0),
        float(sight.min()),
        h_max,
    )
    ok = result[0] >= 0.0 and result[1] >= 0.0 and result[2] > 0.0 and h_max <= 0.0
    names = ("leader wall clearance", "follower wall clearance", "line of sight", "max h_k")
    failed = [
        f"{n} {v:.4g} m" if i < 3 else f"{n} {v:.4g}"
        for i, (n, v) in enumerate(zip(names, result, strict=True))
        if (v < 0.0 if i < 2 else (v <= 0.0 if i == 2 else v > 0.0))
    ]
    reason = (
        f"proved over the whole mission (to t = {end:.3f} s) by the leader and follower tubes"
        if ok
        else "not proved by the tubes (conservative boxes): " + "; ".join(failed)
    )
    return ClearanceProof(Verdict.CERTIFIED if ok else Verdict.UNKNOWN, *result, float(end), reason)


def _sight_clearance(
    cellmap: CellMap,
    l_lo: FloatArray,
    l_hi: FloatArray,
    f_lo: FloatArray,
    f_hi: FloatArray,
) -> FloatArray:
    """Per pair: a lower bound of the distance to the (un-inflated) walls of every segment
    from a point of the leader's box to one of the follower's (module docstring)."""
    lc, fc = 0.5 * (l_lo + l_hi), 0.5 * (f_lo + f_hi)
    radius = np.maximum(
        np.hypot(*np.maximum(l_hi - lc, lc - l_lo).T), np.hypot(*np.maximum(f_hi - fc, fc - f_lo).T)
    ) * (1 + RADIUS_RTOL)
    length = np.hypot(*(fc - lc).T)
    count = int(np.ceil(length.max() / SIGHT_SPACING)) + 1
    frac = np.linspace(0.0, 1.0, count)
    d = np.empty(len(lc))
    # SIGHT_CHUNK pairs at a time: wall_distance is point by point, and its (points x walls)
    # temporaries for all pairs at once outgrow the caches (several times slower)
    for first in range(0, len(lc), SIGHT_CHUNK):
        rows = slice(first, first + SIGHT_CHUNK)
        a, b = lc[rows], fc[rows]
        qx = a[:, 0, None] + frac[None, :] * (b[:, 0] - a[:, 0])[:, None]
        qy = a[:, 1, None] + frac[None, :] * (b[:, 1] - a[:, 1])[:, None]
        d[rows] = cellmap.wall_distance(qx, qy).min(axis=1)
    spacing = length / (count - 1)
    return d - radius - 0.5 * spacing - WALL_SLACK
