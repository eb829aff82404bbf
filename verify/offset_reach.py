"""A proved bound on the follower's lateral offset |y_F| at each corner: box reachability.

The turn model (:mod:`models.turning`) needs Y >= |y_F(t*)|, the follower's offset from the
leader's line of travel when L reaches the exit face. Certifying K (or the ultimate set U)
does not bound it: the line-of-sight law regulates rho and phi, not theta (where F is around
L). This module proves it for the mission's own start poses and leader plan.

Method (Müller's theorem for differential inequalities): boxes B(t) = [lo(t), hi(t)] of the
polar state (rho, theta, phi) of :func:`models.closed_loop.polar_closed_loop`, piecewise
linear in t with step h, such that on [t_n, t_n + h]

    lo_i'  <=  min { f_i(x, v_L) : x in B(tau), x_i = lo_i(tau), v_L in V(tau) }
    hi_i'  >=  max { f_i(x, v_L) : x in B(tau), x_i = hi_i(tau), v_L in V(tau) },

then every solution starting in B(0) stays in B(t) (a solution leaving through face i would
have to cross lo_i with a smaller slope). Each step encloses those faces by interval
arithmetic (outward rounded, :mod:`verify.interval`) over *slabs*: the tube hull of the step
with coordinate i confined to where lo_i(tau) can be, checked a posteriori (the slab guessed
must contain the slope found, else it is widened and the step redone). Slopes carry a strict
slack ``STRICT_SLACK``. sign() switches of the law (12a) enter as their Filippov set [-1, 1]
*including* the switching surface itself (F slides on rho = r_d), via
:class:`FilippovIntervals`.

V(tau), the leader's inputs, come from :func:`leader_schedule`: per window of the
deterministic plan, the hull of the sampled (u_L, w_L) (with one neighbouring sample on each
side) and w_L widened by a stated margin -- the same kind of stated margin as the per-cell
w_LM of :mod:`verify.mission_tune`; u_L takes only the plan's exact values (u_L or 0).

Then |y_F| = rho |sin theta| <= max over the boxes near t*. The bound is sound for the
closed loop (7) + (12) under that leader schedule; it is *not* a statement about other start
poses, and it keeps the turn model's trailer idealisation (:mod:`models.turning`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray

from models import symbols as s
from models.closed_loop import polar_closed_loop
from models.parameters import LawKind
from verify.interval import Interval, NumpyIntervals, point
from verify.interval_codegen import Program, compile_program, run

FloatArray = NDArray[np.float64]

#: Integration step h [s] of the box tube.
REACH_STEP = 0.02
#: Width [s] of a window of the leader schedule (a multiple of REACH_STEP).
SCHEDULE_WINDOW = 0.2
#: Absolute widening [rad/s] of every window's w_L range (on top of the relative margin).
W_FLOOR = 1e-3
#: Strict slack on every face slope [state units / s] (Müller needs strict inequalities).
STRICT_SLACK = 1e-9
#: Pieces per free coordinate when a face slab is enclosed (tighter than one box).
SLAB_SPLITS = 2
#: Re-tries of one step with a widened slab guess before the reach gives up.
MAX_SLAB_TRIES = 16
#: Relative and absolute widening of a slab guess that was too narrow.
GUESS_GROWTH, GUESS_FLOOR = 0.5, 1e-6

Progress = Callable[[str], None]


class FilippovIntervals(NumpyIntervals):
    """:class:`NumpyIntervals` whose sign() is [-1, 1] wherever the box touches 0.

    The plain backend gives sign([0, e]) = [0, 1]: right for a function value, but a
    Filippov solution *on* the switching surface may use any value of the hull.
    """

    @staticmethod
    def sign(a: Interval) -> tuple[Interval, NDArray[np.bool_]]:
        lo = np.where(a.lo > 0.0, 1.0, -1.0)
        hi = np.where(a.hi < 0.0, -1.0, 1.0)
        return Interval(lo, hi), (a.lo > 0.0) | (a.hi < 0.0)


@dataclass(frozen=True)
class LeaderSchedule:
    """Per time window [edges[j], edges[j+1]]: enclosures of u_L and w_L (rows lo, hi)."""

    edges: FloatArray
    u: FloatArray
    w: FloatArray

    def at(self, t0: float, t1: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """((u_lo, u_hi), (w_lo, w_hi)) over every window meeting [t0, t1]."""
        first = max(int(np.searchsorted(self.edges, t0, side="right")) - 1, 0)
        last = min(int(np.searchsorted(self.edges, t1, side="left")), len(self.u))
        if first >= len(self.u) or last <= first:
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
    return compile_program(list(rates), (*s.POLAR_STATE, *s.LEADER_INPUT, *s.SCENARIO))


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
        sin = NumpyIntervals.sin(Interval(np.float64(lo[1]), np.float64(hi[1])))
        rho = Interval(np.float64(lo[0]), np.float64(hi[0]))
        y = NumpyIntervals.mul(rho, sin)
        return float(max(abs(float(y.lo)), abs(float(y.hi))))


def _slabs(
    tube_lo: FloatArray, tube_hi: FloatArray, faces: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Boxes (lo, hi) of shape (6 * SLAB_SPLITS**2, 3): face slabs of the tube, subdivided.

    ``faces[f] = (start, end)`` of coordinate f // 2 on face f (even: lower, odd: upper).
    """
    pieces = np.linspace(0.0, 1.0, SLAB_SPLITS + 1)
    box_lo, box_hi = [], []
    for f in range(6):
        i = f // 2
        others = [j for j in range(3) if j != i]
        for a in range(SLAB_SPLITS):
            for b in range(SLAB_SPLITS):
                blo, bhi = tube_lo.copy(), tube_hi.copy()
                for j, k in zip(others, (a, b), strict=True):
                    width = tube_hi[j] - tube_lo[j]
                    blo[j] = tube_lo[j] + pieces[k] * width if k else tube_lo[j]
                    last = k + 1 == SLAB_SPLITS
                    bhi[j] = tube_hi[j] if last else tube_lo[j] + pieces[k + 1] * width
                blo[i], bhi[i] = faces[f]
                box_lo.append(blo)
                box_hi.append(bhi)
    return np.array(box_lo), np.array(box_hi)


def _face_slopes(
    program: Program,
    params: Sequence[float],
    box_lo: FloatArray,
    box_hi: FloatArray,
    u: tuple[float, float],
    w: tuple[float, float],
) -> tuple[FloatArray, FloatArray]:
    """(min f_i over the lower slabs of i, max f_i over the upper slabs of i), i = 0, 1, 2."""
    n = box_lo.shape[0]
    state = [Interval(box_lo[:, j], box_hi[:, j]) for j in range(3)]
    ones = np.ones(n)
    v_L = [Interval(ones * u[0], ones * u[1]), Interval(ones * w[0], ones * w[1])]
    consts = [point(ones * p) for p in params]
    rates, _ = run(program, FilippovIntervals, [*state, *v_L, *consts])
    per_face = box_lo.shape[0] // 6
    lower, upper = np.empty(3), np.empty(3)
    for i in range(3):
        lows = rates[i].lo[(2 * i) * per_face : (2 * i + 1) * per_face]
        highs = rates[i].hi[(2 * i + 1) * per_face : (2 * i + 2) * per_face]
        lower[i] = -np.inf if np.isnan(lows).any() else lows.min()
        upper[i] = np.inf if np.isnan(highs).any() else highs.max()
    return lower, upper


def _face_ranges(
    lo: FloatArray, hi: FloatArray, h: float, guess: tuple[FloatArray, ...]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(tube_lo, tube_hi, faces) for slope guesses (a_lo, b_lo, a_hi, b_hi), outward rounded.

    ``faces[f]`` is where coordinate f // 2 of face f can be during the step (even f: the
    lower face, odd f: the upper one).
    """
    a_lo, b_lo, a_hi, b_hi = guess
    faces = np.empty((6, 2))
    faces[0::2, 0], faces[0::2, 1] = _down(lo + h * a_lo), _up(lo + h * b_lo)
    faces[1::2, 0], faces[1::2, 1] = _down(hi + h * a_hi), _up(hi + h * b_hi)
    return faces[0::2, 0], faces[1::2, 1], faces


def _step(
    program: Program,
    params: Sequence[float],
    lo: FloatArray,
    hi: FloatArray,
    h: float,
    u: tuple[float, float],
    w: tuple[float, float],
) -> tuple[FloatArray, FloatArray] | None:
    """The boxes' ends after one step of h (module docstring); None if no slab guess held.

    The accepted slopes satisfy a <= s <= b of the guess whose slabs were enclosed, so the
    faces' paths stay inside those slabs; the strict slack (far above one ulp of the state
    per step) also covers the rounding of lo + h s.
    """
    zero = np.zeros(3)
    m, M = _face_slopes(program, params, *_slabs(*_face_ranges(lo, hi, 0.0, (zero,) * 4)), u, w)
    # First guess of the slope ranges [a, b] (a <= 0 <= b) of the lower and upper faces.
    a_lo = np.minimum(m, 0.0) - GUESS_GROWTH * np.abs(m) - GUESS_FLOOR
    b_lo = np.maximum(m, 0.0) + GUESS_FLOOR
    a_hi = np.minimum(M, 0.0) - GUESS_FLOOR
    b_hi = np.maximum(M, 0.0) + GUESS_GROWTH * np.abs(M) + GUESS_FLOOR
    for _ in range(MAX_SLAB_TRIES):
        guess = (a_lo, b_lo, a_hi, b_hi)
        if not np.all(np.isfinite(guess)):
            return None
        m, M = _face_slopes(program, params, *_slabs(*_face_ranges(lo, hi, h, guess)), u, w)
        s_lo = np.minimum(m - STRICT_SLACK, b_lo)
        s_hi = np.maximum(M + STRICT_SLACK, a_hi)
        ok_lo, ok_hi = s_lo >= a_lo, s_hi <= b_hi
        if ok_lo.all() and ok_hi.all():
            new_lo, new_hi = _down(lo + h * s_lo), _up(hi + h * s_hi)
            return (new_lo, new_hi) if np.all(new_lo <= new_hi) else None
        a_lo = np.where(ok_lo, a_lo, s_lo - GUESS_GROWTH * np.abs(s_lo) - GUESS_FLOOR)
        b_hi = np.where(ok_hi, b_hi, s_hi + GUESS_GROWTH * np.abs(s_hi) + GUESS_FLOOR)
    return None


def _down(x: FloatArray) -> FloatArray:
    return np.nextafter(x, -np.inf)


def _up(x: FloatArray) -> FloatArray:
    return np.nextafter(x, np.inf)


def reach(
    kind: LawKind,
    params: Sequence[float],
    start: tuple[FloatArray, FloatArray],
    schedule: LeaderSchedule,
    t_end: float,
    *,
    step: float = REACH_STEP,
    progress: Progress | None = None,
) -> Reach:
    """The box tube from ``start`` = (lo, hi) of (rho, theta, phi) at t = 0 up to ``t_end``.

    ``params`` are the scenario constants in the order of :data:`models.symbols.SCENARIO`.
    The tube stops early (``failure`` says why) where the polar model stops being valid
    (rho <= 0 or |phi| >= pi/2) or a step finds no consistent slab.
    """
    if kind not in (LawKind.LOS, LawKind.LOS_MEASURED):
        return Reach(np.zeros(1), *(np.atleast_2d(b) for b in start), failure=f"law {kind.value}")
    program = polar_program(kind)
    lo, hi = (np.asarray(b, dtype=np.float64) for b in start)
    times, los, his = [0.0], [lo], [hi]
    n_steps = int(np.ceil(t_end / step))
    failure = None
    for n in range(n_steps):
        t0 = n * step
        u, w = schedule.at(t0, t0 + step)
        nxt = _step(program, params, lo, hi, step, u, w)
        if nxt is None:
            failure = f"no consistent slab at t = {t0:.3f} s"
            break
        lo, hi = nxt
        if lo[0] <= 0.0 or max(abs(lo[2]), abs(hi[2])) >= 0.5 * np.pi:
            failure = f"left the polar model's domain at t = {t0 + step:.3f} s"
            break
        times.append(t0 + step)
        los.append(lo)
        his.append(hi)
        if progress is not None and (n + 1) % 500 == 0:
            progress(f"offset reach: t = {t0 + step:.1f} / {t_end:.1f} s")
    return Reach(np.array(times), np.array(los), np.array(his), failure)
