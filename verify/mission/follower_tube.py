"""A proved bound on the follower's lateral offset |y_F| at each corner: box reachability.

The turn model (:mod:`viscert.models.turning`) needs Y >= |y_F(t*)|, the follower's offset from the
leader's line of travel when L reaches the exit face. Certifying K (or the ultimate set U)
does not bound it: the line-of-sight law regulates rho and phi, not theta (where F is around
L). This module proves it for the mission's own start poses and leader plan.

Method: the box tube of :mod:`viscert.arithmetic.face_lifting` (Müller's theorem, faces enclosed by
outward-rounded interval arithmetic, sign() switches as their Filippov set -- F slides on
rho = r_d) on the polar state (rho, theta, phi) of
:func:`viscert.models.closed_loop.polar_closed_loop`.

The leader's inputs come as a :class:`LeaderSchedule`: per time window, enclosures of
(u_L, w_L). :meth:`viscert.mission.leader_tube.LeaderTube.schedule` gives a proved one (the leader's
plan enclosed); :func:`leader_schedule` builds the fallback from a replay's samples: the hull
per window (with one neighbouring sample on each side) and w_L widened by a stated margin,
u_L with the plan's exact values (u_L or 0).

Then |y_F| = rho |sin theta| <= max over the boxes near t*. The bound is sound for the
closed loop (7) + (12) under that leader schedule, from the map's start poses only.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import cache
from typing import cast

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from viscert.arithmetic.face_lifting import lift
from viscert.arithmetic.interval import NumpyIntervals, scalar_interval
from viscert.arithmetic.interval_codegen import Program, compile_program
from viscert.invariance.budget import Budget, IntegrationStopped, Meter
from viscert.models import symbols as s
from viscert.models.closed_loop import polar_closed_loop
from viscert.models.parameters import LawKind

FloatArray = NDArray[np.float64]

#: Integration step h [s] of the box tube.
REACH_STEP = 0.02
#: Work budget of one box tube: t_end / REACH_STEP steps (the built-in corridor: ~1,300);
#: a stop is a tube failure, reported as such.
REACH_BUDGET = Budget(max_steps=1_000_000, max_seconds=300.0)
#: Width [s] of a window of the leader schedule (a multiple of REACH_STEP).
SCHEDULE_WINDOW = 0.2
#: Absolute widening [rad/s] of every window's w_L range (on top of the relative margin).
W_FLOOR = 1e-3

Progress = Callable[[str], None]


@dataclass(frozen=True)
class LeaderSchedule:
    """Per time window [edges[j], edges[j+1]]: enclosures of u_L and w_L (rows lo, hi)."""

    edges: FloatArray
    u: FloatArray
    w: FloatArray

    def at(self, t0: float, t1: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """((u_lo, u_hi), (w_lo, w_hi)) over every window meeting [t0, t1]."""
        first = max(int(np.searchsorted(self.edges, t0, side="right")) - 1, 0)
        last = min(max(int(np.searchsorted(self.edges, t1, side="left")), first + 1), len(self.u))
        if t0 < self.edges[0] or t1 > self.edges[-1] or last <= first:
            raise ValueError(f"time: got [{t0}, {t1}], expected inside [0, {self.edges[-1]}]")
        u, w = self.u[first:last], self.w[first:last]
        return (float(u[:, 0].min()), float(u[:, 1].max())), (
            float(w[:, 0].min()),
            float(w[:, 1].max()),
        )


def leader_schedule(
    t: FloatArray,
    inputs: FloatArray,
    *,
    margin: float,
    window: float = SCHEDULE_WINDOW,
    floor: float = W_FLOOR,
) -> LeaderSchedule:
    """Windows of the sampled leader inputs ``inputs[:, (u_L, w_L)]`` at times ``t``.

    Each window takes the samples inside it and one more on each side; w_L's hull is widened
    by (margin - 1) max|w_L| + floor on both sides (a stated margin, not a proof).
    """
    if margin < 1.0:
        raise ValueError(f"margin: got {margin}, expected >= 1")
    n = max(int(np.ceil(t[-1] / window)), 1)
    edges = window * np.arange(n + 1, dtype=np.float64)
    u_rows, w_rows = np.empty((n, 2)), np.empty((n, 2))
    for j in range(n):
        inside = np.flatnonzero((t >= edges[j]) & (t <= edges[j + 1]))
        lo = max(int(inside[0]) - 1 if inside.size else 0, 0)
        hi = min(int(inside[-1]) + 2 if inside.size else len(t), len(t))
        u, w = inputs[lo:hi, 0], inputs[lo:hi, 1]
        pad = (margin - 1.0) * float(np.abs(w).max()) + floor
        u_rows[j] = u.min(), u.max()
        w_rows[j] = w.min() - pad, w.max() + pad
    return LeaderSchedule(edges, u_rows, w_rows)


@cache
def polar_program(kind: LawKind) -> Program:
    """Interval program of the polar closed-loop rates f(rho, theta, phi, u_L, w_L, *scenario)."""
    rates = polar_closed_loop(kind).rates
    entries = cast(Iterable[sp.Expr], rates)  # sympy's Matrix stubs lack __iter__
    return compile_program(list(entries), (*s.POLAR_STATE, *s.LEADER_INPUT, *s.SCENARIO))


@dataclass(frozen=True)
class Reach:
    """The box tube B(t[n]) = [lo[n], hi[n]] (columns rho, theta, phi); ``failure``: cut short."""

    t: FloatArray
    lo: FloatArray
    hi: FloatArray
    failure: str | None = None

    def hull(self, t0: float, t1: float) -> tuple[FloatArray, FloatArray] | None:
        """A box holding every state at times in [t0, t1]; None beyond the tube's end.

        On a step the tube is the hull of its end boxes (lo, hi are linear in between).
        """
        if t1 > self.t[-1] or t0 < self.t[0]:
            return None
        first = max(int(np.searchsorted(self.t, t0, side="right")) - 1, 0)
        last = int(np.searchsorted(self.t, t1, side="left"))
        rows = slice(first, last + 1)
        return self.lo[rows].min(axis=0), self.hi[rows].max(axis=0)

    def lateral_bound(self, t0: float, t1: float) -> float | None:
        """An upper bound of |y_F| = rho |sin theta| over [t0, t1]; None if the tube ends first."""
        box = self.hull(t0, t1)
        if box is None:
            return None
        lo, hi = box
        sin = NumpyIntervals.sin(scalar_interval(np.float64(lo[1]), np.float64(hi[1])))
        rho = scalar_interval(np.float64(lo[0]), np.float64(hi[0]))
        y = NumpyIntervals.mul(rho, sin)
        return float(max(abs(float(y.lo)), abs(float(y.hi))))


@dataclass(frozen=True)
class TubeRun:
    """A continuous-time tube with everything :func:`reach` computed it from: a later call
    with the same law, constants, start box and step reuses its steps as long as its leader
    schedule gives the same enclosures (the steps are then the same floats)."""

    kind: LawKind
    params: tuple[float, ...]
    start: tuple[FloatArray, FloatArray]
    schedule: LeaderSchedule
    step: float
    tube: Reach


def _reusable(
    run: TubeRun | None,
    kind: LawKind,
    params: tuple[float, ...],
    start: tuple[FloatArray, FloatArray],
    schedule: LeaderSchedule,
    t_end: float,
    step: float,
) -> Reach | None:
    """The leading steps of ``run.tube`` that :func:`reach` would compute again for these
    inputs (None: not one): same inputs, and per step the same length and the same leader
    enclosures over it. Each step of the tube depends on nothing else."""
    if (
        run is None
        or run.kind is not kind
        or run.params != params
        or run.step != step
        or not all(np.array_equal(a, b) for a, b in zip(run.start, start, strict=True))
    ):
        return None
    times, n = run.tube.t, 0
    while n + 1 < times.size:
        t = float(times[n])
        h = min(step, t_end - t)
        if not (t < t_end and t + h == float(times[n + 1])):
            break
        try:
            if run.schedule.at(t, t + h) != schedule.at(t, t + h):
                break
        except ValueError:
            break
        n += 1
    if n == 0:
        return None
    rows = slice(0, n + 1)
    return Reach(times[rows], run.tube.lo[rows], run.tube.hi[rows])


def in_polar_domain(lo: FloatArray, hi: FloatArray) -> bool:
    """rho > 0 and |phi| < pi/2 on the whole box (lo, hi are linear between steps, so the
    ends of a step bound it)."""
    return bool(lo[0] > 0.0 and max(abs(lo[2]), abs(hi[2])) < 0.5 * np.pi)


def reach(
    kind: LawKind,
    params: Sequence[float],
    start: tuple[FloatArray, FloatArray],
    schedule: LeaderSchedule,
    t_end: float,
    *,
    step: float = REACH_STEP,
    progress: Progress | None = None,
    budget: Budget = REACH_BUDGET,
    previous: TubeRun | None = None,
) -> Reach:
    """The box tube from ``start`` = (lo, hi) of (rho, theta, phi) at t = 0 up to ``t_end``.

    ``params`` are the scenario constants in the order of :data:`viscert.models.symbols.SCENARIO`.
    The tube stops early (``failure`` says why) where the polar model stops being valid
    (rho <= 0 or |phi| >= pi/2), a step finds no consistent slab or ``budget`` runs out.
    ``previous``: a tube computed before (:func:`reach_run`); the steps it shares with this
    one are taken from it, not computed again (the result is the same).
    """
    if kind not in (LawKind.LOS, LawKind.LOS_MEASURED):
        return Reach(np.zeros(1), *(np.atleast_2d(b) for b in start), failure=f"law {kind.value}")
    program = polar_program(kind)

    def advance(t: float, h: float, history: History) -> tuple[FloatArray, FloatArray] | str:
        try:
            u, w = schedule.at(t, t + h)
        except ValueError:
            return schedule_ended(schedule)
        nxt = lift(program, history[1][-1], history[2][-1], h, [u, w, *((p, p) for p in params)])
        return f"no consistent slab at t = {t:.3f} s" if nxt is None else nxt

    prefix = _reusable(previous, kind, tuple(params), start, schedule, t_end, step)
    return march(start, t_end, advance, step=step, budget=budget, progress=progress, prefix=prefix)


def reach_run(
    kind: LawKind,
    params: Sequence[float],
    start: tuple[FloatArray, FloatArray],
    schedule: LeaderSchedule,
    tube: Reach,
    *,
    step: float = REACH_STEP,
) -> TubeRun:
    """The record of a :func:`reach` call, for the ``previous`` of a later one."""
    lo, hi = (np.array(b, dtype=np.float64) for b in start)
    return TubeRun(kind, tuple(float(p) for p in params), (lo, hi), schedule, step, tube)


def schedule_ended(schedule: LeaderSchedule) -> str:
    """The failure of a tube that outlives its leader schedule."""
    return f"the leader schedule ends at t = {schedule.edges[-1]:.3f} s"


#: The tube so far: (times, lower corners, upper corners), one entry per accepted step.
History = tuple[list[float], list[FloatArray], list[FloatArray]]
#: One step from t of length h: the next box, or why there is none.
Advance = Callable[[float, float, History], "tuple[FloatArray, FloatArray] | str"]


def march(
    start: tuple[FloatArray, FloatArray],
    t_end: float,
    advance: Advance,
    *,
    step: float,
    budget: Budget,
    progress: Progress | None,
    label: str = "offset reach",
    prefix: Reach | None = None,
) -> Reach:
    """The box tube from ``start`` to ``t_end`` by ``advance``, shared by the continuous-time
    and the sampled follower: steps of ``step`` (the last ends at t_end exactly), a stop when
    the budget runs out, ``advance`` returns a failure (no next box, the leader schedule ends)
    or the box leaves the polar model's domain.

    ``prefix``: the first steps, already computed by this same ``advance`` (the caller
    vouches for that, e.g. :func:`reach` by :class:`TubeRun`); the march goes on from its
    last box, its steps counted against the budget."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in start)
    times, los, his = [0.0], [lo], [hi]
    failure = (
        None if in_polar_domain(lo, hi) else "the start box is outside the polar model's domain"
    )
    t, n = 0.0, 0
    meter = Meter(budget)
    if prefix is not None and failure is None:
        for j in range(1, prefix.t.size):
            try:
                meter.step()
            except IntegrationStopped as stop:
                failure = f"{stop.outcome.value} ({stop.reason}) at t = {t:.3f} s"
                break
            t, n = float(prefix.t[j]), n + 1
            times.append(t)
            los.append(prefix.lo[j])
            his.append(prefix.hi[j])
            if progress is not None and n % 500 == 0:
                progress(f"{label}: t = {t:.1f} / {t_end:.1f} s")
        lo, hi = los[-1], his[-1]
    while failure is None and t < t_end:
        try:
            meter.step()
        except IntegrationStopped as stop:
            failure = f"{stop.outcome.value} ({stop.reason}) at t = {t:.3f} s"
            break
        h = min(step, t_end - t)  # the last step ends at t_end exactly
        nxt = advance(t, h, (times, los, his))
        if isinstance(nxt, str):
            failure = nxt
            break
        lo, hi = nxt
        t, n = t + h, n + 1
        if not in_polar_domain(lo, hi):
            failure = f"left the polar model's domain at t = {t:.3f} s"
            break
        times.append(t)
        los.append(lo)
        his.append(hi)
        if progress is not None and n % 500 == 0:
            progress(f"{label}: t = {t:.1f} / {t_end:.1f} s")
    return Reach(np.array(times), np.array(los), np.array(his), failure)
