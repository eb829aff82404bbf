"""Box tubes of followers 2..N and what they prove about a convoy mission (issue 14).

Link 1 (F1 behind L) has today's proved tubes: the leader tube
(:mod:`viscert.mission.leader_tube`, L's world pose and its inputs (u_L, w_L) per window)
and F1's box tube of its polar state (rho, theta, phi) in L's frame
(:func:`viscert.mission.turns.follower_tube`). This module carries them down the chain.

**Inputs handed down along the mission.** Follower i runs its law (12) on its polar state
relative to robot i-1 and robot i-1's inputs. Over step n of link i's tube, the state is in
the hull of the step's end boxes (lo, hi are linear in time on a step,
:func:`viscert.arithmetic.face_lifting.lift`) and robot i-1's inputs are in the schedule's
enclosure for [t_n, t_n+1]; evaluating the law's own expressions
(:func:`viscert.models.closed_loop.polar_closed_loop`, ``u_F``, ``w_F``; compiled by
:mod:`viscert.arithmetic.interval_codegen`) in outward-rounded interval arithmetic over that box,
with sign() as its Filippov hull ([-1, 1] where the box touches the switching surface), therefore
encloses (u_F, w_F) of follower i on the step. Those enclosures, one window per step, are a
:class:`~viscert.mission.follower_tube.LeaderSchedule` for link i+1, whose tube is then the same
face-lifting march (:func:`viscert.mission.follower_tube.march`) as link 1's. The law's
constants may differ per cell (a link's feed-forward u_LM is the box handed down in that cell):
each constant is taken as the interval hull over the cells, so the tube holds whichever cell's
law is running. Every link's tube runs on link 1's time grid (same step, same end).

**Sliding.** The feed-forward -u_LM sign(r_d - rho) of (12a) switches on rho = r_d; a box
touching that surface gets the whole hull +-u_LM, far wider than the follower's speed once it
slides behind its leader. Write rho' = a + b sigma (sigma the sign, :func:`sliding_programs`)
and V = |rho - r_d|. If b - a >= eta and a + b >= eta over every step of the tube (eta > 0),
V' <= -eta wherever V > 0, so V = 0 from t_s = V(0) / eta on. On that set rho' = 0 for almost
every t, and the only value of the Filippov hull with rho' = 0 is sigma_eq = -a / b
(b >= eta > 0): the equivalent control. After t_s the follower's inputs are enclosed at
sigma_eq (sympy solves it from the model's rho'); they hold for almost every t, which is all
the next link's tube needs (its face lifting integrates its inputs).

**World boxes.** Robot i's world pose is robot i-1's plus
:func:`viscert.models.kinematics.follower_offset_global` of its polar state, with heading
theta_{i-1} + beta, beta = theta + pi - phi (:func:`viscert.models.kinematics.cartesian_in_polar`);
evaluated in interval arithmetic over robot i-1's box on step n and link i's step hull, it
holds robot i's pose on the whole step. Robot 0's box on a step is the hull of the leader
tube's pose pieces active in it, robot 1's the hull over those pieces of its composition.

**Checks** on every step up to the leader's latest goal time, with the 1-Lipschitz wall
distance of :mod:`viscert.mission.clearance`: every robot 2..N clear of the inflated walls;
the segment between robot i-1 and robot i (i >= 2) clear of the walls; every pair (i, j)
with j >= 2 (non-consecutive pairs too) farther apart than 2 r_0 (the exact distance of two
axis-aligned boxes, rounded down); h1, h2, h3 <= 0 over link i's polar boxes; and the inputs
of followers 2..N enclosed over the mission (an actuator proof much tighter than the bound
over K that a link hands down). Link 1's walls, sight and view are the mission's own proof.
Anything not proved is UNKNOWN naming the robot, link or pair and its margin; a tube that
cannot be built (no consistent slab, the polar domain left, the budget spent) too, with why.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any, cast

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from viscert.arithmetic.face_lifting import FilippovIntervals, lift
from viscert.arithmetic.interval import Interval, NumpyIntervals
from viscert.arithmetic.interval_codegen import Program, compile_program, run
from viscert.invariance.certificate import Verdict
from viscert.mission.clearance import (
    RADIUS_RTOL,
    WALL_SLACK,
    _constraint_program,
    _lower_distance,
    _pairs,
    _sight_clearance,
)
from viscert.mission.follower_tube import (
    REACH_BUDGET,
    REACH_STEP,
    SCHEDULE_WINDOW,
    History,
    LeaderSchedule,
    Reach,
    march,
    polar_program,
    schedule_ended,
)
from viscert.mission.leader_tube import LeaderTube
from viscert.models import symbols as s
from viscert.models.cellmap import CellMap
from viscert.models.closed_loop import polar_closed_loop
from viscert.models.kinematics import cartesian_in_polar, follower_offset_global
from viscert.models.numeric import cartesian_to_polar, leader_frame
from viscert.models.parameters import LawKind

FloatArray = NDArray[np.float64]
Box = tuple[FloatArray, FloatArray]
#: Per scenario constant (order of :data:`viscert.models.symbols.SCENARIO`): its (lo, hi).
Params = tuple[tuple[float, float], ...]
Progress = Callable[[str], None]

#: Half width of a follower's start box around its start pose in polar coordinates
#: (as link 1's :data:`viscert.mission.turns.START_PAD`; the float transform errs far less).
START_PAD = 1e-9
#: Relative and absolute widening of the computed sliding time (float division, far below).
SLIDE_RTOL, SLIDE_ATOL = 1e-9, 1e-12


@cache
def input_program(kind: LawKind) -> Program:
    """(u_F, w_F) of the law (12) as f(rho, theta, phi, u_L, w_L, *scenario), from the symbolic
    closed loop (the same expressions as the tube's rates)."""
    loop = polar_closed_loop(kind)
    return compile_program([loop.u_F, loop.w_F], (*s.POLAR_STATE, *s.LEADER_INPUT, *s.SCENARIO))


@cache
def pose_program() -> Program:
    """Robot i's world pose (x, y, heading) as f(x_p, y_p, theta_p, rho, theta, phi) of its
    predecessor's pose and its polar state (the inverse of (2) and beta = theta + pi - phi)."""
    x_p, y_p, theta_p = sp.symbols("x_p y_p theta_p", real=True)
    offset = follower_offset_global(theta_p)
    heading = theta_p + cartesian_in_polar()[s.beta]
    return compile_program(
        [x_p + offset[0], y_p + offset[1], heading], (x_p, y_p, theta_p, *s.POLAR_STATE)
    )


def step_hulls(tube: Reach) -> Box:
    """Per step n: the hull of the end boxes n, n+1 (holds the state on the whole step)."""
    return np.minimum(tube.lo[:-1], tube.lo[1:]), np.maximum(tube.hi[:-1], tube.hi[1:])


def _intervals(lo: FloatArray, hi: FloatArray) -> list[Interval]:
    return [Interval(lo[:, j].copy(), hi[:, j].copy()) for j in range(lo.shape[1])]


def _constants(params: Params, n: int) -> list[Interval]:
    return [Interval(np.full(n, lo), np.full(n, hi)) for lo, hi in params]


@cache
def sliding_programs(kind: LawKind) -> dict[str, Program] | None:
    """The sliding-mode forms of the law over (rho, theta, phi, u_L, w_L, *scenario), or None
    when its only switch is not sign(r_d - rho), or when rho', u_F or w_F is not affine in
    that sign (then the Filippov hull is used throughout).

    With sigma for that sign, the range rate is rho' = a + b sigma (:func:`polar_closed_loop`):
    ``reach`` gives (b - a, a + b), the rates of approach to rho = r_d from above and below;
    ``sliding`` gives (u_F, w_F) at sigma_eq = -a / b, the one value of the Filippov hull
    that keeps rho' = 0 (module docstring).
    """
    loop = polar_closed_loop(kind)
    switch = sp.sign(s.r_d - s.rho)
    rate = cast(sp.Expr, loop.rates[0])
    signs = set().union(*(e.atoms(sp.sign) for e in (loop.u_F, loop.w_F, rate)))
    if signs != {switch}:
        return None
    sigma = sp.Symbol("sigma", real=True)
    rho_dot = sp.expand(rate.subs(switch, sigma))
    # The Filippov velocity is a convex combination of the two sides' fields; it equals the
    # field at sigma_eq (and the inputs handed down are (u_F, w_F) at sigma_eq) only when all
    # three are affine in sigma. True of the los laws; a law where it fails gets no sliding step.
    if any(
        sp.diff(sp.expand(e.subs(switch, sigma)), sigma, 2) != 0 for e in (rate, loop.u_F, loop.w_F)
    ):
        return None
    a, b = cast(sp.Expr, rho_dot.subs(sigma, 0)), sp.diff(rho_dot, sigma)
    equivalent = -a / b
    u_eq, w_eq = (
        cast(sp.Expr, sp.simplify(e.subs(switch, sigma).subs(sigma, equivalent)))
        for e in (loop.u_F, loop.w_F)
    )
    args = (*s.POLAR_STATE, *s.LEADER_INPUT, *s.SCENARIO)
    return {
        "reach": compile_program([b - a, a + b], args),
        "sliding": compile_program([u_eq, w_eq], args),
    }


def sliding_from(kind: LawKind, params: Params, tube: Reach, args: Sequence[Interval]) -> float:
    """A time after which the follower of ``tube`` slides on rho = r_d (inf: not proved).

    If V = |rho - r_d| has V' <= -eta < 0 wherever V > 0 in the tube (the rates of approach
    ``reach`` of :func:`sliding_programs` >= eta over every step), V(t) <= V(0) - eta t, so
    rho = r_d from t_s = V(0) / eta on, and V stays 0 after (it cannot grow from 0).
    """
    programs = sliding_programs(kind)
    if programs is None:
        return math.inf
    (above, below), _ = run(programs["reach"], FilippovIntervals, args)
    eta = float(min(np.min(above.lo), np.min(below.lo)))
    r_d = params[s.SCENARIO.index(s.r_d)]
    if not eta > 0.0 or r_d[0] != r_d[1]:
        return math.inf
    v0 = max(abs(float(tube.lo[0, 0]) - r_d[0]), abs(float(tube.hi[0, 0]) - r_d[0]))
    return (v0 / eta) * (1 + SLIDE_RTOL) + SLIDE_ATOL


def follower_inputs(
    kind: LawKind, params: Params, tube: Reach, leader: LeaderSchedule
) -> LeaderSchedule | str:
    """Enclosures of the follower's own (u_F, w_F) per step of its ``tube`` under its
    ``leader``'s schedule: the next link's leader schedule (module docstring); or why not.

    On steps after the proved sliding time (:func:`sliding_from`) the law's equivalent
    control (:func:`sliding_programs`), elsewhere the Filippov hull of the law.
    """
    lo, hi = step_hulls(tube)
    n = lo.shape[0]
    if n == 0:
        return "the tube has no step"
    v = np.empty((n, 4))
    try:
        for k in range(n):
            (u_lo, u_hi), (w_lo, w_hi) = leader.at(float(tube.t[k]), float(tube.t[k + 1]))
            v[k] = u_lo, u_hi, w_lo, w_hi
    except ValueError:
        return schedule_ended(leader)
    args = [*_intervals(lo, hi), Interval(v[:, 0], v[:, 1]), Interval(v[:, 2], v[:, 3])]
    args += _constants(params, n)
    (u, w), _ = run(input_program(kind), FilippovIntervals, args)
    rows = np.column_stack([u.lo, u.hi, w.lo, w.hi])
    t_s = sliding_from(kind, params, tube, args)
    slide = tube.t[:-1] >= t_s
    if slide.any():
        programs = sliding_programs(kind)
        assert programs is not None  # a finite t_s needs them
        (u_eq, w_eq), _ = run(programs["sliding"], FilippovIntervals, args)
        eq = np.column_stack([u_eq.lo, u_eq.hi, w_eq.lo, w_eq.hi])
        rows[slide] = eq[slide]
    if not np.all(np.isfinite(rows)):
        return "the follower's inputs are not enclosed (a non-finite bound)"
    return LeaderSchedule(tube.t.copy(), rows[:, :2].copy(), rows[:, 2:].copy())


def link_tube(
    kind: LawKind,
    params: Params,
    start: Box,
    schedule: LeaderSchedule,
    t_end: float,
    *,
    label: str,
    progress: Progress | None = None,
) -> Reach:
    """Link i's polar box tube from ``start`` under its predecessor's ``schedule``: the march
    of :func:`viscert.mission.follower_tube.reach`, with each constant an interval."""
    if kind not in (LawKind.LOS, LawKind.LOS_MEASURED):
        return Reach(np.zeros(1), *(np.atleast_2d(b) for b in start), failure=f"law {kind.value}")
    program = polar_program(kind)

    def advance(t: float, h: float, history: History) -> Box | str:
        try:
            u, w = schedule.at(t, t + h)
        except ValueError:
            return schedule_ended(schedule)
        nxt = lift(program, history[1][-1], history[2][-1], h, [u, w, *params])
        return f"no consistent slab at t = {t:.3f} s" if nxt is None else nxt

    return march(
        start, t_end, advance, step=REACH_STEP, budget=REACH_BUDGET, progress=progress, label=label
    )


def polar_start(ahead: tuple[float, float, float], behind: tuple[float, float, float]) -> Box:
    """The polar start box of the robot at pose ``behind`` relative to the one at ``ahead``."""
    centre = np.array(cartesian_to_polar()(*leader_frame()(*ahead, *behind)), dtype=np.float64)
    return centre - START_PAD, centre + START_PAD


def compose(ahead: Box, polar: Box) -> Box:
    """World pose boxes (rows x, y, heading) of the robots whose polar boxes relative to the
    robots at pose boxes ``ahead`` are ``polar`` (rows matched); outward-rounded."""
    out, _ = run(pose_program(), NumpyIntervals, [*_intervals(*ahead), *_intervals(*polar)])
    return np.column_stack([o.lo for o in out]), np.column_stack([o.hi for o in out])


def _hull_per_step(step: NDArray[np.intp], box: Box, n: int) -> Box:
    lo, hi = np.full((n, box[0].shape[1]), np.inf), np.full((n, box[0].shape[1]), -np.inf)
    np.minimum.at(lo, step, box[0])
    np.maximum.at(hi, step, box[1])
    return lo, hi


def box_gap(a: Box, b: Box) -> FloatArray:
    """Per row: a lower bound of the distance between two axis-aligned (x, y) boxes."""
    dx = np.maximum(np.maximum(b[0][:, 0] - a[1][:, 0], a[0][:, 0] - b[1][:, 0]), 0.0)
    dy = np.maximum(np.maximum(b[0][:, 1] - a[1][:, 1], a[0][:, 1] - b[1][:, 1]), 0.0)
    return np.maximum(np.hypot(dx, dy) * (1 - RADIUS_RTOL) - WALL_SLACK, 0.0)


@dataclass(frozen=True)
class ConvoyTubes:
    """The tubes of every link and what they prove (lower bounds in m: > 0 is safe)."""

    verdict: Verdict
    reason: str
    #: Per link 1..N its polar box tube (those built before a failure).
    tubes: tuple[Reach, ...] = field(default=(), repr=False)
    #: Per robot 0..N: world boxes (lo, hi) of (x, y, heading) per step.
    boxes: tuple[Box, ...] = field(default=(), repr=False)
    #: Per robot 2..N: min wall clearance - r_0; per link 2..N: the sight clearance.
    wall_clearance: tuple[float, ...] = ()
    sight_clearance: tuple[float, ...] = ()
    #: Per pair (i, j), j >= 2: a lower bound of their distance minus 2 r_0.
    separation: tuple[tuple[int, int, float], ...] = ()
    #: Per link 2..N: max h_k over its tube.
    h_max: tuple[float, ...] = ()
    #: Per follower 2..N: proved max |u_F|, max |w_F| over the mission.
    inputs: tuple[tuple[float, float], ...] = ()
    until: float = math.nan

    def to_json(self) -> dict[str, Any]:
        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return {
            "verdict": self.verdict.value,
            "reason": self.reason,
            "until": num(self.until),
            "wall_clearance": [
                {"robot": i, "clearance": num(v)} for i, v in enumerate(self.wall_clearance, 2)
            ],
            "sight_clearance": [
                {"link": i, "clearance": num(v)} for i, v in enumerate(self.sight_clearance, 2)
            ],
            "separation": [{"robots": [i, j], "margin": num(d)} for i, j, d in self.separation],
            "h_max": [{"link": i, "h_max": num(v)} for i, v in enumerate(self.h_max, 2)],
            "inputs": [
                {"follower": i, "u_F": num(u), "w_F": num(w)}
                for i, (u, w) in enumerate(self.inputs, 2)
            ],
        }


@dataclass(frozen=True)
class LinkLaw:
    """Link i's law: its kind and the hull over the cells of its scenario constants."""

    kind: LawKind
    params: Params


def prove_convoy_tubes(
    cellmap: CellMap,
    leader: LeaderTube,
    first: Reach,
    laws: Sequence[LinkLaw],
    *,
    progress: Progress | None = None,
) -> ConvoyTubes:
    """Tubes of robots 2..N behind link 1's ``first`` tube and the checks (module docstring).

    ``laws[i - 1]`` is link i's law (i = 1..N). Sound: every claim rests on the tubes.
    """
    say = progress or (lambda _msg: None)
    if leader.failure is not None or not leader.spans:
        return ConvoyTubes(Verdict.UNKNOWN, f"no leader tube: {leader.failure}")
    end = leader.spans[-1].end[1]  # the latest time the leader can reach its goal
    if first.t[-1] < end:
        why = f"link 1's tube ends at {first.t[-1]:.3f} s: {first.failure}"
        return ConvoyTubes(Verdict.UNKNOWN, why, (first,))
    steps = int(np.argmax(first.t >= end))  # the steps up to the one reaching ``end``
    t = first.t[: steps + 1]
    first = Reach(t, first.lo[: steps + 1], first.hi[: steps + 1], first.failure)
    schedule = leader.schedule(float(first.t[-1]), SCHEDULE_WINDOW)
    if schedule is None:
        return ConvoyTubes(Verdict.UNKNOWN, "the leader tube gives no schedule", (first,))
    handed = follower_inputs(laws[0].kind, laws[0].params, first, schedule)
    if isinstance(handed, str):
        return ConvoyTubes(Verdict.UNKNOWN, f"follower 1's inputs: {handed}", (first,))
    pieces = np.concatenate([span.pose_boxes() for span in leader.spans])
    step, piece = _pairs(pieces, t)
    if np.any(np.bincount(step, minlength=steps) == 0):
        return ConvoyTubes(Verdict.UNKNOWN, "a step has no leader piece (tube gap)", (first,))
    leader_box = (pieces[piece][:, 2:5], pieces[piece][:, 5:8])
    polar_1 = step_hulls(first)
    f1 = compose(leader_box, (polar_1[0][step], polar_1[1][step]))
    boxes = [_hull_per_step(step, leader_box, steps), _hull_per_step(step, f1, steps)]
    inputs, polars, tubes = [handed], [polar_1], [first]
    starts = [cellmap.start_leader, cellmap.start_follower, *cellmap.convoy_starts]
    poses = [(p.x, p.y, p.theta) for p in starts]
    for i in range(2, len(laws) + 1):
        law = laws[i - 1]
        say(f"convoy tubes: link {i} (follower {i} behind follower {i - 1})")
        tube = link_tube(
            law.kind,
            law.params,
            polar_start(poses[i - 1], poses[i]),
            inputs[-1],
            float(t[-1]),
            label=f"link {i} tube",
            progress=say,
        )
        tubes.append(tube)
        if tube.failure is not None or not np.array_equal(tube.t, t):
            why = f"link {i}'s tube stops at t = {tube.t[-1]:.3f} s: {tube.failure}"
            return ConvoyTubes(Verdict.UNKNOWN, why, tuple(tubes))
        handed = follower_inputs(law.kind, law.params, tube, inputs[-1])
        if isinstance(handed, str):
            return ConvoyTubes(Verdict.UNKNOWN, f"follower {i}'s inputs: {handed}", tuple(tubes))
        inputs.append(handed)
        polars.append(step_hulls(tube))
        boxes.append(compose(boxes[-1], polars[-1]))
        if not all(np.all(np.isfinite(b)) for b in boxes[-1]):
            why = f"follower {i}'s world boxes are not finite"
            return ConvoyTubes(Verdict.UNKNOWN, why, tuple(tubes))
    return _checks(cellmap, tuple(tubes), boxes, polars, inputs, laws, end)


def _checks(
    cellmap: CellMap,
    tubes: tuple[Reach, ...],
    boxes: Sequence[Box],
    polars: Sequence[Box],
    inputs: Sequence[LeaderSchedule],
    laws: Sequence[LinkLaw],
    end: float,
) -> ConvoyTubes:
    """The checks on every robot's world boxes and every link's polar boxes per step."""
    r_0 = cellmap.r_0
    xy = [(lo[:, :2], hi[:, :2]) for lo, hi in boxes]
    walls = tuple(float(_lower_distance(cellmap, *b).min() - r_0) for b in xy[2:])
    sight = tuple(
        float(_sight_clearance(cellmap, *xy[i - 1], *xy[i]).min()) for i in range(2, len(xy))
    )
    pairs = tuple(
        (i, j, float(box_gap(xy[i], xy[j]).min() - 2.0 * r_0))
        for i, j in itertools.combinations(range(len(xy)), 2)
        if j >= 2
    )
    h_max = []
    program = _constraint_program(cellmap.scenario.footprint)
    for polar, law in zip(polars[1:], laws[1:], strict=True):
        consts = _constants(law.params, polar[0].shape[0])
        h, _ = run(program, NumpyIntervals, [*_intervals(*polar), *consts])
        h_max.append(float(max(float(np.max(v.hi)) for v in h)))
    # max |x| over [lo, hi] is max(|lo|, |hi|)
    bounds = tuple((float(np.abs(sch.u).max()), float(np.abs(sch.w).max())) for sch in inputs[1:])
    failed = [f"robot {i} wall clearance {v:.4g} m" for i, v in enumerate(walls, 2) if v < 0.0]
    failed += [f"link {i} line of sight {v:.4g} m" for i, v in enumerate(sight, 2) if v <= 0.0]
    failed += [f"robots {i} and {j} separation {d:.4g} m" for i, j, d in pairs if d <= 0.0]
    failed += [f"link {i} max h_k {v:.4g}" for i, v in enumerate(h_max, 2) if v > 0.0]
    if failed:
        verdict = Verdict.UNKNOWN
        reason = "not proved by the tubes (conservative boxes): " + "; ".join(failed)
    else:
        verdict = Verdict.CERTIFIED
        reason = (
            f"walls, sight lines, pairwise separation and view of followers 2..{len(tubes)}"
            f" proved over the whole mission (to t = {end:.3f} s) by the tubes of every robot"
            f" (clearance >= {min(walls):.3g} m, separation margin >= "
            f"{min(d for _, _, d in pairs):.3g} m)"
        )
    return ConvoyTubes(
        verdict, reason, tubes, tuple(boxes), walls, sight, pairs, tuple(h_max), bounds, end
    )
