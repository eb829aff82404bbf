"""The follower's box tube for a sampled follower: period T_S, latency TAU, bounded noise.

The continuous-time tube (:func:`viscert.mission.follower_tube.reach`) integrates the law (12)
at the current state. A sampled follower holds, at time t, the command c = law(m) computed
from the measurement m = q(s) + e of a sample s in [max(0, t - H), t], H = TAU + T_S (any
phase: the command computed at t_k applies on [t_k + TAU, t_{k+1} + TAU); before the first
one arrives the follower holds the command of the sample at t = 0), with |e_rho| <= E_R,
|e_phi| <= E_PHI (theta and, for the ``los`` feed-forward, v_L are taken at the sample
without error). Here q = (rho, theta, phi) and m also carries v_L(s) for ``los``.

**The argument.** Write law(m) = g(m, sigma(m)) with sigma the vector of the law's sign()
terms, sigma_i(m) = sign(a_i(m)), and g smooth in m for fixed sigma and affine in sigma
(both checked symbolically on the law of :func:`viscert.models.sampled.measured_command`).
Then, exactly,

    c = g(q(t), sigma(m)) + d,   d = g(m, sigma(m)) - g(q(t), sigma(m)),
    sigma_i(m) = sign(a_i(q(t)) + delta_i),   delta_i = a_i(m) - a_i(q(t)).

Both m and q(t) lie in the box M: the hull of the tube's boxes over [t - H, t] (q(s), q(t)),
widened by the noise; so does the segment between them. By the mean-value theorem

    |d|       <= sum_j sup_M |dg/dm_j| (sigma in [-1, 1]) Delta_j,
    |delta_i| <= sum_j sup_M |da_i/dm_j| Delta_j,
    Delta_j   =  min(V_j H, width of the tube hull in j) + E_j   (E_j: the noise of m_j),

with V_j a bound of |dq_j/dt| over [t - H, t]: the open-loop rates (7) enclosed over the
tube hull, every command held then (the law over the hull of [t - 2H, t] widened by the
noise) and the leader's inputs (its schedule over [t - 2H, t]); for v_L, Delta is the width
of that schedule. So the sampled loop is the continuous loop with the sign() arguments
shifted by delta and the command shifted by d, two bounded inputs: the face-lifting tube
(:func:`viscert.arithmetic.face_lifting.lift`) of q' = f(q, g(q, sign(a(q) + delta)) + d,
v_L) keeps the law's contraction (the smooth part acts on the face's own state), and the
sign() of u_F switches only on faces within |delta| of r_d, where its jump 2 u_LM is part
of the inclusion; elsewhere it is exact.

**The circularity** (the bounds of a step need the step's own box) is broken as in
Picard-Lindelöf: the step is lifted for guessed bounds, the bounds are recomputed from the
resulting tube (the hull of the step's end boxes holds every B(tau) of the step), and the
step is accepted only if they lie inside the guess, else the guess is widened and the step
redone. A solution leaving the step's tube would leave it first at some tau*, having stayed
inside until then, so its d and delta were inside the recomputed bounds, hence inside the
guess, for which the lifted tube holds it (Müller's theorem with strict slack): a
contradiction. ``PAD`` widens the tube hull a little so that the bounds hold on a
neighbourhood of the tube.

**Where it is conservative.** One Lipschitz bound per step over the whole hull M, the full
age H whatever the phase, |e| at its bound in every coordinate, and the jump term on every
face within |delta| of the switching surface.

With all four time fields zero this *is* the continuous-time tube (:func:`sampled_reach`
returns :func:`viscert.mission.follower_tube.reach`).
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cache
from typing import cast

import numpy as np
import sympy as sp
from viscert.arithmetic.face_lifting import lift
from viscert.arithmetic.interval import Interval, NumpyIntervals
from viscert.arithmetic.interval_codegen import Program, compile_program, run
from viscert.invariance.budget import Budget
from viscert.mission.follower_tube import (
    REACH_BUDGET,
    REACH_STEP,
    FloatArray,
    History,
    LeaderSchedule,
    Progress,
    Reach,
    TubeRun,
    in_polar_domain,
    march,
    reach,
    schedule_ended,
)
from viscert.models import symbols as s
from viscert.models.closed_loop import open_loop_polar_rates
from viscert.models.parameters import LawKind, TimeModel
from viscert.models.sampled import MEASURED, measured_command

#: Widening of the tube hull (state units) behind the bounds of d and delta (docstring).
PAD = 1e-9
#: Tries of one step with a widened guess of the bounds before the tube gives up.
MAX_BOUND_TRIES = 8
#: Relative and absolute widening of a guess of the bounds that was too small.
BOUND_GROWTH, BOUND_FLOOR = 0.25, 1e-9
#: The disturbance inputs: shift of the command (u_F, w_F).
d_u, d_w = sp.symbols("d_u d_w", real=True)
#: The state at the current time, in the order of MEASURED (the law's arguments).
CURRENT: tuple[sp.Symbol, ...] = (s.rho, s.phi, s.theta, s.u_L, s.w_L)


@dataclass(frozen=True)
class SampledLaw:
    """The law split for the argument: d bound, delta bound, rates with (delta, d) inputs.

    ``bounds`` computes, from (*MEASURED, *sigma, *SCENARIO): the gradients dg_u/dm_j,
    dg_w/dm_j and da_i/dm_j (j over MEASURED), in that order. ``rates``: the polar rates of
    q' = f(q, g(q, sign(a(q) + delta)) + d, v_L) of (*POLAR_STATE, *LEADER_INPUT, *delta,
    d_u, d_w, *SCENARIO). ``switches``: the number of sign() terms.
    """

    bounds: Program
    rates: Program
    command: Program
    plant: Program
    switches: int


def _split(expr: sp.Expr, atoms: Sequence[sp.Expr], sigma: Sequence[sp.Symbol]) -> sp.Expr:
    out = cast(sp.Expr, expr.xreplace(dict(zip(atoms, sigma, strict=True))))
    for a in sigma:  # affine in every sign term, jointly: the argument needs it
        for b in sigma:
            if sp.simplify(sp.diff(out, a, b)) != 0:
                raise NotImplementedError(f"the law is not affine in its sign terms: {expr}")
    return out


@dataclass(frozen=True)
class LawSplit:
    """The symbolic pieces of the argument: g_u, g_w (sign terms as sigma), the sign terms'
    arguments a_i (all in MEASURED), and the rates with the (delta, d) inputs."""

    g: tuple[sp.Expr, sp.Expr]
    args: tuple[sp.Expr, ...]
    sigma: tuple[sp.Symbol, ...]
    delta: tuple[sp.Symbol, ...]
    rates: tuple[sp.Expr, ...]


@cache
def law_split(kind: LawKind) -> LawSplit:
    """Split the law of :func:`viscert.models.sampled.measured_command` (module docstring)."""
    u_m, w_m = measured_command(kind)
    atoms = sorted((u_m + w_m).atoms(sp.sign), key=sp.default_sort_key)  # a fixed order
    sigma = tuple(sp.symbols(f"sigma_0:{len(atoms)}", real=True))
    delta = tuple(sp.symbols(f"delta_0:{len(atoms)}", real=True))
    g_u, g_w = _split(u_m, atoms, sigma), _split(w_m, atoms, sigma)
    args = tuple(cast(sp.Expr, a.args[0]) for a in atoms)
    to_current = dict(zip(MEASURED, CURRENT, strict=True))
    shifted = {
        sigma[i]: sp.sign(cast(sp.Expr, args[i].xreplace(to_current)) + delta[i])
        for i in range(len(atoms))
    }
    law_q = [cast(sp.Expr, e.xreplace(to_current)).xreplace(shifted) for e in (g_u, g_w)]
    closed = open_loop_polar_rates().subs(
        {s.u_F: law_q[0] + d_u, s.w_F: law_q[1] + d_w}, simultaneous=True
    )
    rates = tuple(cast(sp.Expr, sp.expand(r)) for r in cast(Iterable[sp.Expr], closed))
    return LawSplit((g_u, g_w), args, sigma, delta, rates)


@cache
def sampled_law(kind: LawKind) -> SampledLaw:
    """The programs of the argument (module docstring) for ``kind``, from the symbolic law."""
    split = law_split(kind)
    grads = [sp.diff(e, m) for e in (*split.g, *split.args) for m in MEASURED]
    if any(g.has(sp.DiracDelta, sp.Derivative, sp.Subs) for g in grads):
        raise NotImplementedError(f"the law of {kind.value} is not piecewise smooth in m")
    open_loop = open_loop_polar_rates()
    return SampledLaw(
        bounds=compile_program(grads, (*MEASURED, *split.sigma, *s.SCENARIO)),
        rates=compile_program(
            list(split.rates),
            (*s.POLAR_STATE, *s.LEADER_INPUT, *split.delta, d_u, d_w, *s.SCENARIO),
        ),
        command=compile_program(list(measured_command(kind)), (*MEASURED, *s.SCENARIO)),
        plant=compile_program(
            list(cast(Iterable[sp.Expr], open_loop)),
            (*s.POLAR_STATE, s.u_F, s.w_F, *s.LEADER_INPUT),
        ),
        switches=len(split.sigma),
    )


def _up(x: float) -> float:
    return float(np.nextafter(np.nextafter(x, np.inf), np.inf))


def _iv(lo: float, hi: float) -> Interval:
    return Interval(np.array([lo]), np.array([hi]))


def _mag(a: Interval) -> float:
    """max |a| over the interval (a NaN enclosure fails closed: inf)."""
    value = float(np.max(np.maximum(np.abs(a.lo), np.abs(a.hi))))
    return value if np.isfinite(value) else np.inf


@dataclass(frozen=True)
class Bounds:
    """|d_u|, |d_w| <= du, dw and |delta_i| <= delta[i] over one step."""

    du: float
    dw: float
    delta: tuple[float, ...]

    def inside(self, other: Bounds) -> bool:
        mine, theirs = (self.du, self.dw, *self.delta), (other.du, other.dw, *other.delta)
        pairs = zip(mine, theirs, strict=True)
        return all(a <= b for a, b in pairs)

    def widened(self) -> Bounds:
        def grow(v: float) -> float:
            return _up(v * (1.0 + BOUND_GROWTH) + BOUND_FLOOR)

        return Bounds(grow(self.du), grow(self.dw), tuple(grow(v) for v in self.delta))

    def inputs(self) -> list[tuple[float, float]]:
        return [*((-v, v) for v in self.delta), (-self.du, self.du), (-self.dw, self.dw)]


def disturbance_bounds(
    law: SampledLaw,
    params: Sequence[float],
    time: TimeModel,
    near: tuple[FloatArray, FloatArray],
    far: tuple[FloatArray, FloatArray],
    leader: tuple[tuple[float, float], tuple[float, float]],
) -> Bounds:
    """Bounds of d and delta (module docstring) from the tube's hulls (sound, outward rounded).

    ``near``: hull (lo, hi) of (rho, theta, phi) over [t - H, t]; ``far``: over [t - 2 H, t];
    ``leader``: the leader's (u_L, w_L) ranges over [t - 2 H, t].
    """
    h, e_r, e_phi = time.horizon, time.range_noise, time.bearing_noise
    consts = [_iv(p, p) for p in params]
    (u_lo, u_hi), (w_lo, w_hi) = leader
    u_L, w_L = _iv(u_lo, u_hi), _iv(w_lo, w_hi)

    def measured(box: tuple[FloatArray, FloatArray], pad: float) -> list[Interval]:
        lo, hi = box
        return [
            _iv(lo[0] - e_r - pad, hi[0] + e_r + pad),
            _iv(lo[2] - e_phi - pad, hi[2] + e_phi + pad),
            _iv(lo[1] - pad, hi[1] + pad),
        ]

    # Every command held over [t - H, t] came from a sample in [t - 2 H, t].
    (c_u, c_w), _ = run(law.command, NumpyIntervals, [*measured(far, PAD), u_L, w_L, *consts])
    lo, hi = near[0] - PAD, near[1] + PAD
    state = [_iv(lo[j], hi[j]) for j in range(3)]
    rates, _ = run(law.plant, NumpyIntervals, [*state, c_u, c_w, u_L, w_L])
    speed = [_mag(r) for r in rates]  # rho, theta, phi
    width = hi - lo
    moved = [min(_up(speed[j] * h), float(width[j])) for j in range(3)]
    # Delta in the order of MEASURED: rho_m, phi_m, theta_m, u_Lm, w_Lm.
    spread = [
        _up(moved[0] + e_r),
        _up(moved[2] + e_phi),
        moved[1],
        _up(u_hi - u_lo),
        _up(w_hi - w_lo),
    ]
    sigma = [_iv(-1.0, 1.0)] * law.switches
    grads, _ = run(law.bounds, NumpyIntervals, [*measured(near, PAD), u_L, w_L, *sigma, *consts])
    k = len(MEASURED)

    def bound(row: int) -> float:
        total = 0.0
        for j in range(k):
            g = _mag(grads[row * k + j])
            if g > 0.0:
                total = _up(total + _up(g * spread[j]))
        return total

    return Bounds(bound(0), bound(1), tuple(bound(2 + i) for i in range(law.switches)))


def _hull(
    times: list[float], los: list[FloatArray], his: list[FloatArray], t0: float
) -> tuple[FloatArray, FloatArray]:
    """Hull of the stored boxes over [t0, now] (with the box just before t0)."""
    first = max(bisect.bisect_right(times, t0) - 1, 0)
    return np.min(los[first:], axis=0), np.max(his[first:], axis=0)


Range = tuple[float, float]


def _step(
    law: SampledLaw,
    params: Sequence[float],
    time: TimeModel,
    history: History,
    t: float,
    h: float,
    now: tuple[Range, Range],
    leader: tuple[Range, Range],
    guess: Bounds | None,
) -> tuple[tuple[FloatArray, FloatArray] | None, Bounds | None]:
    """One step [t, t + h] from the last box of ``history`` (module docstring: the guess of
    the bounds is accepted only if the bounds recomputed from the step's tube lie inside it).

    Return the next box (None: no guess held) and the guess for the next step.
    """
    times, los, his = history
    lo, hi = los[-1], his[-1]
    H = time.horizon
    consts = [(p, p) for p in params]

    tail = max(bisect.bisect_right(times, t - 2.0 * H) - 1, 0)
    times, los, his = times[tail:], los[tail:], his[tail:]

    def bounds_for(step_lo: FloatArray, step_hi: FloatArray) -> Bounds:
        # Over the step, samples are at most H old: [t - H, t + h] and [t - 2 H, t + h].
        rows = ([*times, t + h], [*los, step_lo], [*his, step_hi])
        return disturbance_bounds(
            law, params, time, _hull(*rows, t - H), _hull(*rows, t - 2.0 * H), leader
        )

    if guess is None:
        guess = bounds_for(lo, hi).widened()
    for _ in range(MAX_BOUND_TRIES):
        nxt = lift(law.rates, lo, hi, h, [*now, *guess.inputs(), *consts])
        if nxt is None:
            return None, None
        if not in_polar_domain(*nxt):
            return nxt, guess  # the caller reports the domain
        found = bounds_for(np.minimum(lo, nxt[0]), np.maximum(hi, nxt[1]))
        if found.inside(guess):
            return nxt, found.widened()  # the next step starts from this step's bounds
        guess = found.widened()
    return None, None


def sampled_reach(
    kind: LawKind,
    params: Sequence[float],
    time: TimeModel,
    start: tuple[FloatArray, FloatArray],
    schedule: LeaderSchedule,
    t_end: float,
    *,
    step: float = REACH_STEP,
    progress: Progress | None = None,
    budget: Budget = REACH_BUDGET,
    previous: TubeRun | None = None,
) -> Reach:
    """The box tube of the sampled follower from ``start`` up to ``t_end`` (module docstring).

    Same contract as :func:`viscert.mission.follower_tube.reach`, for the follower that holds
    ``time``'s delayed, noisy commands; the continuous-time tube when ``time`` is zero (only
    that one reuses the steps of ``previous``).
    """
    if time.continuous:
        return reach(
            kind,
            params,
            start,
            schedule,
            t_end,
            step=step,
            progress=progress,
            budget=budget,
            previous=previous,
        )
    if kind not in (LawKind.LOS, LawKind.LOS_MEASURED):
        return Reach(np.zeros(1), *(np.atleast_2d(b) for b in start), failure=f"law {kind.value}")
    law = sampled_law(kind)
    guess = None

    def advance(t: float, h: float, history: History) -> tuple[FloatArray, FloatArray] | str:
        nonlocal guess
        try:
            u, w = schedule.at(t, t + h)
            leader = schedule.at(max(t - 2.0 * time.horizon, 0.0), t + h)
        except ValueError:
            return schedule_ended(schedule)
        nxt, guess = _step(law, params, time, history, t, h, (u, w), leader, guess)
        return f"no consistent slab or disturbance bound at t = {t:.3f} s" if nxt is None else nxt

    return march(
        start,
        t_end,
        advance,
        step=step,
        budget=budget,
        progress=progress,
        label="sampled offset reach",
    )
