"""A proved tube of the leader's own plan: sound turn-rate bounds per cell and in time.

The leader's motion does not depend on F, so it is one deterministic hybrid trajectory
(:mod:`viscert.models.leader_plan`, simulated in :mod:`viscert.mission.simulation`). A simulation
samples it;
this module *encloses* it, phase by phase, so the bounds taken from it are proved:

* **field** of cell k: the state (rho_L, psi_L, e) of
  :func:`viscert.models.leader_plan.approach_frame_law` (polar coordinates about the exit midpoint,
  heading error) in a box tube (:mod:`viscert.arithmetic.face_lifting`), from
  the start pose or the previous phase's end box, until the hand-over line
  a = -EXIT_CAPTURE (the exit event t*) or, in the last cell, the goal circle. On each step
  w_L (17) is enclosed over the step's hull box.
* **point turn** (lambda_1): u_L = 0, w_L = +-w_LM for exactly asin(r_d / R_L) / w_LM.
* **arc**: u_L = u_L, w_L = +-u_L / R_L until L's heading is the next exit normal; its end
  E is the start pose moved by the exact circle geometry (interval arithmetic).

The turn direction is the sign of the next field's rate (17) at the exit pose box; it must
be decided (else the tube stops). Event times are intervals; the spans of the phases overlap
where their order is uncertain, and a time window of :meth:`LeaderTube.schedule` takes the
hull of every span that may be active in it. The tube stops (``failure``) rather than guess:
a step with no consistent slab, |e| >= pi, or a box reaching a field centre.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import cache
from typing import cast

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from viscert.arithmetic import interval_codegen
from viscert.arithmetic.face_lifting import FilippovIntervals, lift
from viscert.arithmetic.interval import Interval, NumpyIntervals, scalar_interval
from viscert.arithmetic.interval_codegen import Program, compile_program, run
from viscert.invariance.budget import Budget, IntegrationStopped, Meter
from viscert.mission.follower_tube import LeaderSchedule
from viscert.models.cellmap import CellMap
from viscert.models.derivation_cache import cached
from viscert.models.leader_plan import (
    APPROACH_ARGS,
    APPROACH_STATE,
    ARC_ARGS,
    EXIT_CAPTURE,
    LAW_ARGS,
    Leg,
    a_face,
    approach_frame_law,
    approach_to_face,
    arc_position,
    b_face,
    c_x,
    c_y,
    e_head,
    is_corner,
    leader_field_exprs,
    leader_plan,
    psi_p,
    theta_L,
)
from viscert.models.leader_plan import X as X_L
from viscert.models.leader_plan import Y as Y_L

FloatArray = NDArray[np.float64]
Box = tuple[FloatArray, FloatArray]
Times = tuple[float, float]

#: Largest and smallest step [s] of the field tubes, and the step as a fraction of the time
#: L needs to reach the field centre (rho_L / u_L).
LEADER_STEP, MIN_STEP, STEP_FRACTION = 0.05, 5e-4, 0.2
#: Largest heading change [rad] of one step while L turns onto its field.
HEADING_STEP = 2e-3
#: Half width of the start box around the start pose in face coordinates (rounding of the
#: transform is far below it).
START_PAD = 1e-9
#: Relative and absolute widening of times computed in floating point (durations, and float
#: sums of up to ~1e5 steps: their error is below 1e5 ulps, 2e-11 relative).
TIME_RTOL, TIME_ATOL = 1e-10, 1e-12
#: Ulps the quotient r_d / R and the value asin(r_d / R) of the point turn are widened by
#: (an IEEE division is correctly rounded: 1 ulp; glibc's asin errs by < 1 ulp): the
#: soundness of the heading box after the point turn rests on them (point_turn_angle).
DIVISION_ULPS, ASIN_ULPS = 1, 2
#: Longest field phase [s] before the tube gives up (the leader never reaches its exit).
MAX_FIELD_TIME = 1000.0
#: Work budget of one leader tube (all field steps of all legs): the built-in corridor takes
#: ~1,000 steps; a stop is a tube failure (the caller then falls back to a stated margin).
TUBE_BUDGET = Budget(max_steps=1_000_000, max_seconds=300.0)
#: Pieces per coordinate when w_L is enclosed over a step's hull box.
W_SPLITS = 2
#: Pieces of a corner arc's sweep, each with its own pose box.
ARC_PIECES = 128

Progress = Callable[[str], None]
I = NumpyIntervals  # noqa: E741 -- the interval operations, read like a module


@cache
def _programs() -> dict[str, Program]:
    """Interval programs generated from the symbolic leader law (one source); generated once
    per machine (:mod:`viscert.models.derivation_cache`, keyed by this module and the
    interval code generator besides the models)."""
    sources = (__file__, interval_codegen.__file__)
    return cached(("leader tube programs",), _generate_programs, sources=sources)


def _generate_programs() -> dict[str, Program]:
    from viscert.models import symbols as s

    rates, w = approach_frame_law()
    _, varphi, w_global = leader_field_exprs()
    local_varphi = varphi.subs({c_x: 0, c_y: 0, psi_p: 0, X_L: a_face, Y_L: b_face})
    # Approach coordinates -> global pose (rotation by psi_p about the centre (c_x, c_y)).
    to_ab = approach_to_face()
    a, b = to_ab[a_face], to_ab[b_face]
    pose = [
        c_x + a * sp.cos(psi_p) - b * sp.sin(psi_p),
        c_y + a * sp.sin(psi_p) + b * sp.cos(psi_p),
        psi_p + local_varphi.subs({**to_ab}) + e_head,  # {**}: subs' key type
    ]
    # ... and back: (a, b) in the face frame, rho_L = |(a, b)|, psi_L = atan2(-b, -a).
    da, db = X_L - c_x, Y_L - c_y
    a_expr = da * sp.cos(psi_p) + db * sp.sin(psi_p)
    b_expr = -da * sp.sin(psi_p) + db * sp.cos(psi_p)
    e_expr = s.wrap(theta_L - psi_p - local_varphi.subs({a_face: a_expr, b_face: b_expr}))
    approach = [sp.sqrt(a_expr**2 + b_expr**2), sp.atan2(-b_expr, -a_expr), e_expr]
    entries = lambda m: list(cast(Iterable[sp.Expr], m))  # noqa: E731 -- Matrix stubs lack __iter__
    return {
        "rates": compile_program(entries(rates), APPROACH_ARGS),
        "w": compile_program([w], APPROACH_ARGS),
        "to_global": compile_program(pose, (*APPROACH_STATE, c_x, c_y, psi_p)),
        "to_approach": compile_program(approach, (X_L, Y_L, theta_L, c_x, c_y, psi_p)),
        "w_global": compile_program([w_global], LAW_ARGS),
        "arc": compile_program(entries(arc_position()), ARC_ARGS),
    }


def _eval(program: Program, box: Box, consts: tuple[float, ...]) -> Box:
    """Enclosures of the outputs over one box (lo, hi) of the leading args."""
    out = _eval_many(program, box[0][None, :], box[1][None, :], consts)
    half = len(out) // 2
    return np.array([v[0] for v in out[:half]]), np.array([v[0] for v in out[half:]])


def _w_over(box: Box, u: float, k: float) -> tuple[float, float]:
    """Enclosure of w_L (17) over a box of (rho_L, psi_L, e), W_SPLITS pieces per coordinate."""
    ((w_lo, w_hi),) = _w_over_many(box[0][None, :], box[1][None, :], u, k)
    return float(w_lo), float(w_hi)


def _w_over_many(lo: FloatArray, hi: FloatArray, u: float, k: float) -> FloatArray:
    """Rows (w_lo, w_hi): :func:`_w_over` of every box (rows of ``lo``, ``hi``) in one run of
    the program (its operations are row by row, so each row is what one box alone gives)."""
    n_box = lo.shape[0]
    # (box, coordinate, cut): np.linspace's points, computed per element (linspace's own
    # rounding switches for the whole array when one row has zero width)
    step = (hi - lo) / W_SPLITS
    cuts = np.stack([lo + m * step for m in range(W_SPLITS)] + [hi], axis=-1)
    grid = np.array(np.meshgrid(*[range(W_SPLITS)] * 3, indexing="ij")).reshape(3, -1)
    pieces = grid.shape[1]
    args = [
        Interval(cuts[:, j, grid[j]].reshape(-1), cuts[:, j, grid[j] + 1].reshape(-1))
        for j in range(3)
    ]
    n = n_box * pieces
    args += [Interval(np.full(n, u), np.full(n, u)), Interval(np.full(n, k), np.full(n, k))]
    (w,), _ = run(_programs()["w"], FilippovIntervals, args)
    w_lo, w_hi = w.lo.reshape(n_box, pieces), w.hi.reshape(n_box, pieces)
    bad = np.isnan(w_lo).any(axis=1) | np.isnan(w_hi).any(axis=1)
    out = np.column_stack([w_lo.min(axis=1), w_hi.max(axis=1)])
    out[bad] = (-math.inf, math.inf)
    return out


class SpanKind(enum.StrEnum):
    """The phases of the leader's plan a :class:`Span` can enclose (see the module text)."""

    FIELD = "field"
    POINT_TURN = "point turn"
    ARC = "arc"


@dataclass(frozen=True)
class Span:
    """One phase of the leader: active from some time in ``start`` to some time in ``end``.

    ``u``, ``w``: enclosures of (u_L, w_L) over the phase. A field span also has ``steps``:
    rows (t0, t1, w_lo, w_hi), w_L over local times [t0, t1] after its (uncertain) start.
    ``poses``: rows (t0, t1, x_lo, y_lo, theta_lo, x_hi, y_hi, theta_hi), a box holding L's
    global pose at every local time in [t0, t1].
    """

    kind: SpanKind
    cell: int
    start: Times
    end: Times
    u: tuple[float, float]
    w: tuple[float, float]
    steps: FloatArray | None = field(default=None, repr=False)
    poses: FloatArray = field(default_factory=lambda: np.zeros((0, 8)), repr=False)

    def pose_boxes(self) -> FloatArray:
        """The ``poses`` rows in absolute time: (t_lo, t_hi, box...) with the start's spread
        (and the time slack of :func:`_slack`)."""
        out = self.poses.copy()
        out[:, 0] = _slack(out[:, 0] + self.start[0], -1.0)
        out[:, 1] = _slack(out[:, 1] + self.start[1], 1.0)
        return out


@dataclass(frozen=True)
class LeaderTube:
    """The spans of the leader's plan, each corner's exit-event interval, and ``failure``."""

    spans: tuple[Span, ...]
    exits: dict[int, Times]
    failure: str | None
    complete_cells: frozenset[int] = frozenset()

    def field_bound(self, cell: int) -> float | None:
        """A proved bound of |w_L| in the field phase of ``cell``; None if not enclosed."""
        if cell not in self.complete_cells:
            return None
        ws = [
            max(-s.w[0], s.w[1]) for s in self.spans if s.kind == SpanKind.FIELD and s.cell == cell
        ]
        return max(ws) if ws else None

    def schedule(self, t_end: float, window: float) -> LeaderSchedule | None:
        """Windows of [0, t_end] with the hull of (u_L, w_L) of every span active in each;
        None if the tube does not enclose the leader up to ``t_end``."""
        if not self.spans:
            return None
        # After a failure the next phase may start at the last span's earliest end.
        last = self.spans[-1]
        covered = last.end[0] if self.failure is not None else last.end[1]
        if t_end > covered or t_end <= 0.0:
            return None
        n = max(math.ceil(t_end / window), 1)
        edges = np.minimum(window * np.arange(n + 1, dtype=np.float64), t_end)
        edges[-1] = t_end  # claims nothing beyond t_end
        u = np.tile([math.inf, -math.inf], (n, 1))
        w = np.tile([math.inf, -math.inf], (n, 1))
        for span in self.spans:
            if span.steps is None:
                pieces = [(span.start[0], span.end[1], span.w)]
            else:
                pieces = [
                    (_slack(span.start[0] + t0, -1.0), _slack(span.start[1] + t1, 1.0), (wl, wh))
                    for t0, t1, wl, wh in span.steps
                ]
            for t0, t1, (wl, wh) in pieces:
                j = (edges[:-1] <= t1) & (edges[1:] >= t0)
                u[j, 0] = np.minimum(u[j, 0], span.u[0])
                u[j, 1] = np.maximum(u[j, 1], span.u[1])
                w[j, 0] = np.minimum(w[j, 0], wl)
                w[j, 1] = np.maximum(w[j, 1], wh)
        if not np.all(np.isfinite(u)) or not np.all(np.isfinite(w)):
            return None  # a window no span covers
        return LeaderSchedule(edges, u, w)


def _eval_many(
    program: Program, lo: FloatArray, hi: FloatArray, consts: tuple[float, ...]
) -> list[FloatArray]:
    """Enclosures of the outputs over many boxes (rows of lo, hi): [lo_0, ..., hi_0, ...]."""
    n = lo.shape[0]
    args = [Interval(lo[:, j].copy(), hi[:, j].copy()) for j in range(lo.shape[1])]
    args += [Interval(np.full(n, c), np.full(n, c)) for c in consts]
    out, _ = run(program, FilippovIntervals, args)
    return [o.lo for o in out] + [o.hi for o in out]


def _arc_pieces(
    pose: Box, theta0: Interval, sweep: Interval, s: float, R: float, u: float
) -> FloatArray:
    """Pose boxes of the arc in ARC_PIECES pieces of its sweep, with their local times.

    The heading after the fraction f of the sweep is theta0 + s f sweep, reached at local
    time f sweep R / u; the position is :func:`viscert.models.leader_plan.arc_position` there.
    """
    f = np.arange(ARC_PIECES + 1) / ARC_PIECES
    f_lo, f_hi = f[:-1], f[1:]
    turn = I.mul(I.mul(scalar_interval(np.float64(s), np.float64(s)), Interval(f_lo, f_hi)), sweep)
    heading = I.add(theta0, turn)
    xy = _arc_points(pose, theta0, heading, s * R)
    t0 = f_lo * float(sweep.lo) * R / u
    t1 = f_hi * float(sweep.hi) * R / u
    t0, t1 = t0 * (1 - TIME_RTOL) - TIME_ATOL, t1 * (1 + TIME_RTOL) + TIME_ATOL
    return np.column_stack([t0, t1, xy[0], xy[1], heading.lo, xy[2], xy[3], heading.hi])


def _arc_points(pose: Box, theta0: Interval, heading: Interval, signed_R: float) -> list:
    """[x_lo, y_lo, x_hi, y_hi] of L on the arc from ``pose`` (heading theta0) at ``heading``."""
    n = np.size(heading.lo)
    lo = np.column_stack([np.full(n, pose[0][0]), np.full(n, pose[0][1]), np.full(n, theta0.lo)])
    hi = np.column_stack([np.full(n, pose[1][0]), np.full(n, pose[1][1]), np.full(n, theta0.hi)])
    lo = np.column_stack([lo, np.broadcast_to(heading.lo, (n,))])
    hi = np.column_stack([hi, np.broadcast_to(heading.hi, (n,))])
    return _eval_many(_programs()["arc"], lo, hi, (signed_R,))


def _axial(box: Box) -> tuple[float, float]:
    """Enclosure of rho_L cos(psi_L) = -a (the distance before the centre) over the box."""
    rho = scalar_interval(np.float64(box[0][0]), np.float64(box[1][0]))
    psi = scalar_interval(np.float64(box[0][1]), np.float64(box[1][1]))
    d = I.mul(rho, I.cos(psi))
    return float(d.lo), float(d.hi)


def _slack(t: FloatArray | float, side: float) -> FloatArray | float:
    """``t`` moved by TIME_RTOL |t| + TIME_ATOL towards ``side`` (-1 earlier, +1 later).

    Local times are float sums of the steps, off from the real sums by far less than this.
    """
    return t + side * (TIME_RTOL * np.abs(t) + TIME_ATOL)


def point_turn_angle(r_d: float, R: float) -> tuple[float, float]:
    """An enclosure of gamma = asin(r_d / R), the lambda_1 point turn, in float arithmetic.

    A fixed absolute pad is not enough here: the float error of r_d / R is amplified by
    asin'(x) = 1 / sqrt(1 - x^2), unbounded as R -> r_d. asin is increasing, so the
    enclosure [x_lo, x_hi] of the quotient (DIVISION_ULPS each side) maps to
    [asin(x_lo), asin(x_hi)], widened by ASIN_ULPS for libm's own error.
    """
    x = r_d / R
    x_lo, x_hi = x, x
    for _ in range(DIVISION_ULPS):
        x_lo, x_hi = math.nextafter(x_lo, -math.inf), math.nextafter(x_hi, math.inf)
    lo, hi = math.asin(max(x_lo, 0.0)), math.asin(min(x_hi, 1.0))
    for _ in range(ASIN_ULPS):
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
    return max(lo, 0.0), hi


def _widen(times: Times, duration: tuple[float, float]) -> Times:
    lo = times[0] + duration[0]
    hi = times[1] + duration[1]
    return lo - TIME_RTOL * abs(lo) - TIME_ATOL, hi + TIME_RTOL * abs(hi) + TIME_ATOL


#: Field phases enclosed so far, by their inputs: (end box, t*), the span, steps taken.
_FIELDS: dict[tuple[object, ...], tuple[tuple[Box, Times], Span, int]] = {}
#: Field phases kept at most (a map has a few legs; tubes for a few radii are asked for).
MAX_FIELDS = 64


class _Builder:
    """Walks the legs of the plan, appending spans (private to :func:`leader_tube`)."""

    def __init__(
        self, cellmap: CellMap, R_L: dict[int, float], say: Progress, budget: Budget = TUBE_BUDGET
    ) -> None:
        self.meter = Meter(budget)
        self.plan = leader_plan(cellmap, R_L)
        self.u, self.k = self.plan.u_L, self.plan.k_L
        self.w_LM = cellmap.scenario.leader.w_LM
        self.r_d = cellmap.scenario.formation.r_d
        self.spans: list[Span] = []
        self.exits: dict[int, Times] = {}
        self.complete: set[int] = set()
        self.say = say

    def centre(self, leg: Leg) -> tuple[float, float, float]:
        return (*leg.centre, leg.direction)

    def field(self, k: int, start: Box, t0: Times) -> tuple[Box, Times] | str:
        """The field phase of leg k from the box ``start`` of (rho_L, psi_L, e): (end box, t*).

        A phase enclosed before from the same inputs (another tube of this plan for other
        radii shares its first leg) is taken from :data:`_FIELDS`, its steps charged to the
        budget; the span and the end are the same floats either way.
        """
        leg, last = self.plan.legs[k], k == len(self.plan.legs) - 1
        key = (
            k,
            self.centre(leg),
            last,
            self.plan.goal_stop if last else None,
            self.u,
            self.k,
            start[0].tobytes(),
            start[1].tobytes(),
            t0,
        )
        found = _FIELDS.get(key)
        if found is not None and self.meter.steps + found[2] <= self.meter.budget.max_steps:
            (end, t_event), span, steps = found
            self.meter.steps += steps
            try:
                self.meter.check()
            except IntegrationStopped:
                self.meter.steps -= steps  # over the wall-time budget: enclose it afresh
            else:
                self.spans.append(span)
                self.complete.add(k)
                return (end[0].copy(), end[1].copy()), t_event
        before = self.meter.steps
        out = self._field(k, start, t0)
        if not isinstance(out, str):
            if len(_FIELDS) >= MAX_FIELDS:
                _FIELDS.clear()
            _FIELDS[key] = (
                ((out[0][0].copy(), out[0][1].copy()), out[1]),
                self.spans[-1],
                self.meter.steps - before,
            )
        return out

    def _field(self, k: int, start: Box, t0: Times) -> tuple[Box, Times] | str:
        """:meth:`field`, computed."""
        legs = self.plan.legs
        last = k == len(legs) - 1
        lo, hi = start
        steps, hulls, local = [], [], 0.0
        first: float | None = None
        cross_lo, cross_hi = np.full(3, math.inf), np.full(3, -math.inf)
        while local < MAX_FIELD_TIME:
            try:
                self.meter.step()
            except IntegrationStopped as stop:
                return f"leg {k}: {stop.outcome.value} ({stop.reason}) at local t = {local:.2f} s"
            # Steps shrink with rho_L (psi_L' ~ u / rho_L: a fixed fraction of the way left) and
            # while the heading turns fast (|e'| = k_L |e|: the first-order slab error).
            turning = self.k * max(abs(float(lo[2])), abs(float(hi[2])))
            h = min(LEADER_STEP, STEP_FRACTION * float(lo[0]) / self.u)
            h = max(MIN_STEP, min(h, HEADING_STEP / turning if turning > 0.0 else h))
            consts = [(self.u, self.u), (self.k, self.k)]
            nxt = lift(_programs()["rates"], lo, hi, h, consts)
            if nxt is None:
                return f"no consistent slab in the field of leg {k} at local t = {local:.2f} s"
            hull = (np.minimum(lo, nxt[0]), np.maximum(hi, nxt[1]))
            if max(abs(hull[0][2]), abs(hull[1][2])) >= math.pi:
                return f"heading error reaches pi in the field of leg {k}"
            if hull[0][0] <= 0.0:
                return f"the tube reaches the field centre of leg {k}"
            steps.append((local, local + h))
            hulls.append((local, local + h, *hull[0], *hull[1]))
            if last:  # the goal circle rho_L = goal_stop
                if hull[0][0] <= self.plan.goal_stop and first is None:
                    first = local
                done = nxt[1][0] <= self.plan.goal_stop
            else:  # the hand-over line a = -rho_L cos(psi_L) = -EXIT_CAPTURE
                if _axial(hull)[0] <= EXIT_CAPTURE and first is None:
                    first = local
                if first is not None:
                    cross_lo = np.minimum(cross_lo, hull[0])
                    cross_hi = np.maximum(cross_hi, hull[1])
                done = _axial(nxt)[1] <= EXIT_CAPTURE
            lo, hi = nxt
            local += h
            if done:
                break
        else:
            return f"leg {k}: the leader does not reach its exit within {MAX_FIELD_TIME:g} s"
        assert first is not None  # done implies a possible crossing before
        t_event = _widen(t0, (first, local))
        boxes = np.array(hulls)
        # w_L (17) over every step's hull box, all steps in one run (as _w_over one by one)
        rows = np.column_stack([steps, _w_over_many(boxes[:, 2:5], boxes[:, 5:8], self.u, self.k)])
        w_span = (float(rows[:, 2].min()), float(rows[:, 3].max()))
        poses = _eval_many(
            _programs()["to_global"], boxes[:, 2:5], boxes[:, 5:8], self.centre(legs[k])
        )
        pose_rows = np.column_stack([boxes[:, :2], *poses])
        span = Span(SpanKind.FIELD, k, t0, t_event, (self.u, self.u), w_span, rows, pose_rows)
        self.spans.append(span)
        self.complete.add(k)
        return (cross_lo, cross_hi), t_event

    def turn(self, k: int, pose: Box, t_star: Times) -> tuple[Box, Times] | str:
        """Point turn and arc of corner k from the global pose box at t*: (pose at E, t_E)."""
        legs = self.plan.legs
        nxt, R = legs[k + 1], legs[k].turn_radius
        assert R is not None
        w_lo, w_hi = _eval(_programs()["w_global"], pose, (*self.centre(nxt), self.u, self.k))
        w_next = (float(w_lo[0]), float(w_hi[0]))
        if w_next[0] <= 0.0 <= w_next[1]:
            return f"corner {k}: the turn direction (sign of w_L of the next field) is undecided"
        s = 1.0 if w_next[0] > 0.0 else -1.0
        theta = scalar_interval(np.float64(pose[0][2]), np.float64(pose[1][2]))
        t = t_star
        if (
            self.r_d < R
        ):  # the lambda_1 point turn by gamma (viscert.mission.simulation.lambda_1_heading)
            gamma_lo, gamma_hi = point_turn_angle(self.r_d, R)
            duration = (gamma_lo / self.w_LM, gamma_hi / self.w_LM)
            t_end = _widen(t, duration)
            angle = (s * gamma_lo, s * gamma_hi) if s > 0 else (s * gamma_hi, s * gamma_lo)
            turned = I.add(theta, scalar_interval(np.float64(angle[0]), np.float64(angle[1])))
            heading = (float(min(theta.lo, turned.lo)), float(max(theta.hi, turned.hi)))
            row = [0.0, duration[1] * (1 + TIME_RTOL) + TIME_ATOL]
            row += [pose[0][0], pose[0][1], heading[0], pose[1][0], pose[1][1], heading[1]]
            spin = (s * self.w_LM, s * self.w_LM)
            span = Span(SpanKind.POINT_TURN, k, t, t_end, (0.0, 0.0), spin, None, np.array([row]))
            self.spans.append(span)
            theta = turned
            t = t_end
        target = nxt.direction
        sweep = I.mul(
            scalar_interval(np.float64(s), np.float64(s)),
            I.add(scalar_interval(np.float64(target), np.float64(target)), I.neg(theta)),
        )
        shift = 2.0 * math.pi * math.floor(float(sweep.lo) / (2.0 * math.pi))
        sweep = I.add(sweep, scalar_interval(np.float64(-shift), np.float64(-shift)))
        if not (float(sweep.lo) > 0.0 and float(sweep.hi) < 2.0 * math.pi):
            return f"corner {k}: the arc's sweep angle is undecided"
        duration = (float(sweep.lo) * R / self.u, float(sweep.hi) * R / self.u)
        t_E = _widen(t, duration)
        arc_poses = _arc_pieces(pose, theta, sweep, s, R, self.u)
        rate = (s * self.u / R, s * self.u / R)
        self.spans.append(Span(SpanKind.ARC, k, t, t_E, (self.u, self.u), rate, None, arc_poses))
        # E: on the arc where the heading is the next exit normal (exactly).
        x_lo, y_lo, x_hi, y_hi = _arc_points(pose, theta, scalar_interval(target, target), s * R)
        end = (
            np.array([float(x_lo[0]), float(y_lo[0]), target]),
            np.array([float(x_hi[0]), float(y_hi[0]), target]),
        )
        return end, t_E

    def to_approach(self, k: int, pose: Box) -> Box:
        return _eval(_programs()["to_approach"], pose, self.centre(self.plan.legs[k]))

    def run(self, start_pose: tuple[float, float, float]) -> str | None:
        legs = self.plan.legs
        start = np.array(start_pose, dtype=np.float64)
        pose = (start, start)
        box = self.to_approach(0, pose)
        box = (box[0] - START_PAD, box[1] + START_PAD)
        t: Times = (0.0, 0.0)
        for k in range(len(legs)):
            self.say(f"leader tube: field of '{legs[k].cell_name}'")
            out = self.field(k, box, t)
            if isinstance(out, str):
                return out
            end, t = out
            if k == len(legs) - 1:
                return None
            self.exits[k] = t
            pose = _eval(_programs()["to_global"], end, self.centre(legs[k]))
            if is_corner(legs[k].exit_face, legs[k + 1].exit_face):
                turned = self.turn(k, pose, t)
                if isinstance(turned, str):
                    return turned
                pose, t = turned
            box = self.to_approach(k + 1, pose)
        return None


def leader_tube(
    cellmap: CellMap,
    R_L: dict[int, float],
    *,
    progress: Progress | None = None,
    budget: Budget = TUBE_BUDGET,
) -> LeaderTube:
    """The proved tube of the map's leader plan with corner radii ``R_L``, within ``budget``."""
    builder = _Builder(cellmap, dict(R_L), progress or (lambda _msg: None), budget)
    start = cellmap.start_leader
    failure = builder.run((start.x, start.y, start.theta))
    spans, exits, done = tuple(builder.spans), dict(builder.exits), frozenset(builder.complete)
    return LeaderTube(spans, exits, failure, done)
