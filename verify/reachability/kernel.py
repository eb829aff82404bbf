"""The invariance kernel of K: a sound inner estimate and a witnessed outer estimate.

Inner (a proof): K itself when :func:`viscert.invariance.certify.certify` certifies it;
otherwise the union of the family members (:mod:`viscert.reachability.family`) proved
invariant, searched as: for each half angle alpha' on ALPHA_FRACTIONS of alpha, the member
with the full front if it is certified, else the largest range cap R' found by bisection.
Its volume is the sound lower bound of :mod:`viscert.reachability.volume`.

Outer (witnesses): a seeded Monte Carlo sample of K, uniform in (x, y, beta). A sampled state
outside the inner set is *outside* when a candidate leader signal of the screen
(:mod:`viscert.reachability.screen`) drives it out AND the exact-law replay confirms it.
The outer fraction is that Monte Carlo estimate (with a 95 % Clopper-Pearson interval); it
is a statistical statement about volume, while every single witness is checked.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from viscert.invariance.certificate import Verdict
from viscert.models.numeric import cartesian_to_polar, polar_to_cartesian
from viscert.models.parameters import Scenario
from viscert.reachability.family import (
    Member,
    MemberResult,
    certify_member,
    chamfer_member,
    full_member,
)
from viscert.reachability.replay import LeaderSignal, Replay, replay
from viscert.reachability.screen import candidate_signals, screen
from viscert.reachability.volume import InnerBox, in_member, inner_boxes, k_volume

#: Half angles alpha' / alpha of the members searched (largest first).
ALPHA_FRACTIONS = (1.0, 0.975, 0.95, 0.925, 0.9, 0.85, 0.8, 0.7, 0.6, 0.5)
#: Bisection steps on the range cap R' of one half angle.
CAP_STEPS = 10
#: The corner chamfer (:func:`_chamfered`): segments, depth profile, junction angles tried
#: (relative shrink of the capped member's front angle) and bisection steps on its depth.
CHAMFER_SEGMENTS = 12
CHAMFER_POWER = 2.0
CHAMFER_JUNCTIONS = (0.0, 0.01)
CHAMFER_STEPS = 8
#: Monte Carlo samples of the outer estimate, and its seed.
OUTER_SAMPLES = 200
OUTER_SEED = 0
#: Horizon [s] of the screened and replayed leader signals.
WITNESS_HORIZON = 10.0
#: Replays spent confirming witnesses in one search; states left over count as unknown. A
#: count, not wall time, so that the answer is the same on a busy machine (a replay of the
#: WITNESS_HORIZON takes milliseconds, so this bounds a search to about a minute).
WITNESS_REPLAYS = 5_000
#: Optional wall time [s] for confirming witnesses (default: none; then the answer depends on
#: the machine's load).
WITNESS_BUDGET = math.inf
#: A queried state must be inside a member by this much (polar rounding) to be ``inside``.
QUERY_TOL = 1e-9
#: Confidence of the Monte Carlo interval.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Witness:
    """A start state, the leader signal and the replay that shows it leaving K."""

    q0: tuple[float, float, float]
    signal: LeaderSignal
    replay: Replay

    def to_json(self, *, trajectory: bool = False) -> dict[str, Any]:
        return {
            "q0": list(self.q0),
            "leader": self.signal.to_json(),
            "replay": self.replay.to_json(trajectory=trajectory),
        }


@dataclass(frozen=True)
class InnerEstimate:
    """Certified members, their inner boxes and the volume fraction of K they cover."""

    invariant: bool
    members: tuple[MemberResult, ...]
    boxes: tuple[InnerBox, ...]
    fraction: float
    seconds: float

    def contains(self, rho: float, phi: float) -> bool:
        return any(in_member(m.member, rho, phi, tol=QUERY_TOL) for m in self.members)


def inner_estimate(scenario: Scenario) -> InnerEstimate:
    """The sound inner estimate (see the module docstring)."""
    from viscert.invariance.certify import certify

    start = time.perf_counter()
    whole = full_member(scenario)
    volume = k_volume(scenario)
    cert = certify(scenario, method="auto")
    if cert.verdict is Verdict.CERTIFIED:
        result = MemberResult(whole, Verdict.CERTIFIED, cert.margin, cert.faces)
        boxes = tuple(inner_boxes([whole], whole.alpha))
        return InnerEstimate(True, (result,), boxes, 1.0, time.perf_counter() - start)
    found: list[MemberResult] = []
    # Members keep a collision face at 2 r_0 even without h3 in K: the laws are singular at
    # rho = 0, where no side face could be certified.
    rho_lo = 2 * scenario.formation.r_0
    for fraction in ALPHA_FRACTIONS:
        alpha = whole.alpha * fraction
        top = whole.front / math.cos(alpha)
        best = _try(scenario, Member(alpha, whole.front, top, rho_lo))
        if best is None:
            lo, hi = scenario.formation.r_d, top
            for _ in range(CAP_STEPS):
                mid = 0.5 * (lo + hi)
                result = _try(scenario, Member(alpha, whole.front, mid, rho_lo))
                if result is None:
                    hi = mid
                else:
                    lo, best = mid, result
        if best is not None:
            found.append(best)
        if best is not None and best.member.cap >= top:
            break  # a full-front member: smaller half angles give subsets of it
    chamfered = _chamfered(scenario, found)
    if chamfered is not None:
        found.append(chamfered)
    boxes = tuple(inner_boxes([m.member for m in found], whole.alpha))
    covered = sum(b.volume() for b in boxes) / volume
    return InnerEstimate(False, tuple(found), boxes, min(covered, 1.0), time.perf_counter() - start)


def _chamfered(scenario: Scenario, found: list[MemberResult]) -> MemberResult | None:
    """Refinement at the front's corners: the full-angle member whose corners are cut by a
    convex polyline (CHAMFER_SEGMENTS segments, depth growing like the CHAMFER_POWER of the
    angle past the junction, the shape of the worst leader's barrier there), with the
    least corner depth found by bisection. None without a capped full-angle member."""
    alpha = full_member(scenario).alpha
    capped = [m.member for m in found if m.member.alpha == alpha]
    if not capped or capped[0].cap_angle >= alpha:
        return None
    base = capped[0]
    start = base.cap_angle  # the front is certified up to here under the cap
    hi = base.front - base.cap * math.cos(alpha)  # the cap's own depth at the corner
    best: MemberResult | None = None
    for shrink in CHAMFER_JUNCTIONS:
        a0 = start * (1.0 - shrink)
        angles = np.linspace(a0, alpha, CHAMFER_SEGMENTS + 1)
        shape = ((angles - a0) / (alpha - a0)) ** CHAMFER_POWER
        lo, top = (
            0.0,
            hi
            if best is None
            else best.member.front - best.member.rho_max(alpha) * math.cos(alpha),
        )
        for _ in range(CHAMFER_STEPS):
            mid = 0.5 * (lo + top)
            member = chamfer_member(scenario, alpha, angles, mid * shape, base.rho_lo)
            result = _try(scenario, member)
            if result is None:
                lo = mid
            else:
                top, best = mid, result
    return best


def _try(scenario: Scenario, member: Member) -> MemberResult | None:
    from viscert.models.errors import ParameterError

    try:
        result = certify_member(scenario, member)
    except ParameterError:  # outside the family (e.g. the front below r_d)
        return None
    return result if result.verdict is Verdict.CERTIFIED else None


def sample_k(scenario: Scenario, count: int, seed: int) -> np.ndarray:
    """``count`` states uniform in K (rows x, y, beta), by rejection in (rho^2, phi)."""
    rng = np.random.default_rng(seed)
    sensor = scenario.sensor
    lo = 2 * scenario.formation.r_0 if scenario.include_collision else 0.0
    rows: list[np.ndarray] = []
    have = 0
    while have < count:
        n = 4 * count
        rho = np.sqrt(rng.uniform(lo**2, sensor.L_s**2, n))
        phi = rng.uniform(-sensor.alpha, sensor.alpha, n)
        theta = rng.uniform(-math.pi, math.pi, n)
        keep = rho * np.cos(phi) <= sensor.front_distance
        x, y, beta = polar_to_cartesian(rho[keep], theta[keep], phi[keep])
        rows.append(np.stack([x, y, beta], axis=1))
        have += int(keep.sum())
    return np.concatenate(rows)[:count]


def find_witness(
    scenario: Scenario,
    states: np.ndarray,
    *,
    horizon: float = WITNESS_HORIZON,
    budget: float = WITNESS_BUDGET,
    max_replays: int = WITNESS_REPLAYS,
) -> list[Witness | None]:
    """For each state, a replay-confirmed witness of a candidate signal, or None.

    The signals are tried in a fixed order and at most ``max_replays`` replays are spent, so
    the result does not depend on the machine (``budget``, wall seconds, only if given).
    """
    start = time.monotonic()
    found: list[Witness | None] = [None] * len(states)
    open_rows = np.arange(len(states))
    replays = 0

    def spent() -> bool:
        return replays >= max_replays or time.monotonic() - start > budget

    for signal in candidate_signals(scenario, horizon):
        if not open_rows.size or spent():
            break
        times = screen(scenario, states[open_rows], signal)
        for row, t_exit in zip(open_rows, times, strict=True):
            if not math.isfinite(t_exit) or spent():
                continue
            replays += 1
            q0 = tuple(float(v) for v in states[row])
            # Replay a little past the screened exit only: that bounds the work.
            cut = min(signal.horizon, t_exit * 1.5 + 0.1)
            clipped = _clip(signal, cut)
            result = replay(scenario, q0, clipped)  # type: ignore[arg-type]
            if result.leaves_K:
                found[row] = Witness(q0, clipped, result)  # type: ignore[arg-type]
        open_rows = np.array([r for r in open_rows if found[r] is None], dtype=int)
    return found


def _clip(signal: LeaderSignal, horizon: float) -> LeaderSignal:
    times = [t for t in signal.times if t < horizon] + [horizon]
    return LeaderSignal(tuple(times), signal.inputs[: len(times) - 1])


@dataclass(frozen=True)
class OuterEstimate:
    """Monte Carlo estimate of the volume fraction of K with a confirmed witness."""

    fraction: float
    interval: tuple[float, float]
    samples: int
    inside: int
    outside: int
    seed: int
    witnesses: tuple[Witness, ...] = field(repr=False)
    seconds: float = 0.0


def outer_estimate(
    scenario: Scenario,
    inner: InnerEstimate,
    *,
    samples: int = OUTER_SAMPLES,
    seed: int = OUTER_SEED,
    budget: float = WITNESS_BUDGET,
) -> OuterEstimate:
    """The witnessed outer estimate (module docstring); inner states are never searched."""
    start = time.perf_counter()
    states = sample_k(scenario, samples, seed)
    polar = cartesian_to_polar()
    rho, _, phi = (np.asarray(v, dtype=float) for v in polar(*states.T))
    inside = np.array([inner.contains(r, p) for r, p in zip(rho, phi, strict=True)], dtype=bool)
    rest = np.flatnonzero(~inside)
    witnesses = [w for w in find_witness(scenario, states[rest], budget=budget) if w is not None]
    out = len(witnesses)
    return OuterEstimate(
        fraction=out / samples,
        interval=clopper_pearson(out, samples),
        samples=samples,
        inside=int(inside.sum()),
        outside=out,
        seed=seed,
        witnesses=tuple(witnesses),
        seconds=time.perf_counter() - start,
    )


def clopper_pearson(k: int, n: int) -> tuple[float, float]:
    """The two-sided CONFIDENCE interval of a binomial proportion k / n."""
    from scipy.stats import beta

    tail = (1.0 - CONFIDENCE) / 2.0
    lo = 0.0 if k == 0 else float(beta.ppf(tail, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1.0 - tail, k + 1, n - k))
    return lo, hi


def reach_verdict(inner: InnerEstimate) -> str:
    """``invariant`` (K certified), ``partial`` (a certified member) or ``empty`` (none)."""
    if inner.invariant:
        return "invariant"
    return "partial" if inner.members else "empty"


def with_members_json(inner: InnerEstimate) -> list[dict[str, Any]]:
    return [
        {**m.member.to_json(), "margin": m.margin, "faces": [f.name for f in m.faces]}
        for m in inner.members
    ]
