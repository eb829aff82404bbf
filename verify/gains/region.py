"""The certified (k1, k2) gain region, by a cutting-plane / CEGIS loop.

For a fixed boundary point q and leader input, hdot is affine in (k1, k2), so the safe gain
set S = {k : worst-case hdot(q; k) < 0 for all q in dK} is an intersection of open
half-planes: S is convex. Hence if every vertex of a polygon is certified by the sound
certifier, the whole polygon lies in S (each point of it is a convex combination of
vertices, and S contains every convex combination of its points). That is the argument
behind :attr:`GainRegion.vertices`; a test checks it on random convex combinations.

The loop: dense boundary samples give necessary cuts (an outer estimate of S); a candidate
is taken from a convex program over the cuts (cvxpy + Clarabel, :mod:`viscert.gains.lp`), backed
off towards an interior point, and sent to the sound certifier; a refuted candidate's
counterexample becomes a new cut, an unknown one is backed off further.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from viscert.gains.cuts import Cuts, counterexample_cut, sample_cuts
from viscert.gains.lp import LPStatus, solve_lp
from viscert.gains.polygon import (
    FloatArray,
    convex_hull,
    edges_as_halfplanes,
    nonredundant,
    tightest_per_direction,
)
from viscert.invariance.certificate import Certificate, Verdict
from viscert.models.parameters import Gains, Scenario

DEFAULT_K1_MAX = 20.0
DEFAULT_K2_MAX = 20.0
#: Relative back-offs from a cut-optimal point towards the interior, tried in order.
BACKOFFS: tuple[float, ...] = (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3)
#: Directions of the support points whose hull is the inner polygon.
DEFAULT_DIRECTIONS = 12
#: Rows whose gain coefficients are smaller than this do not depend on the gains.
GAIN_FREE_ATOL = 1e-12
#: Candidates are rounded to this many decimals, so that support points that coincide
#: (several directions landing on one vertex) are certified once.
CANDIDATE_DECIMALS = 9
#: Refuted candidates tolerated per support point before it is given up.
MAX_CUT_ROUNDS = 12

CertifyFn = Callable[[Scenario], Certificate]


@dataclass(frozen=True)
class CertifiedPoint:
    k1: float
    k2: float
    margin: float


@dataclass(frozen=True)
class GainRegion:
    """A proved inner polygon of the safe gain set, inside the box (0, k1_max] x (0, k2_max].

    ``k2_min`` is the least certified k2 (an upper bound of the true infimum) and
    ``k2_min_lower`` the lower bound the cuts prove (no gain pair with smaller k2 is safe);
    likewise ``k1_min`` / ``k1_min_lower`` at ``k2_query``. ``empty_reason`` names the face
    that leaves no safe gains, when that is so.
    """

    vertices: tuple[tuple[float, float], ...]
    halfplanes: tuple[tuple[float, float, float], ...]
    k2_min: float | None
    k2_min_lower: float | None
    k1_min: float | None
    k1_min_lower: float | None
    k2_query: float | None
    box: tuple[float, float]
    points: tuple[CertifiedPoint, ...]
    empty_reason: str
    rounds: int
    cuts: int
    seconds: float
    #: The outer estimate of S from the cuts, as a polygon (for plots; not a proof).
    outer: tuple[tuple[float, float], ...] = ()

    @property
    def empty(self) -> bool:
        return not self.vertices


def default_certifier(scenario: Scenario) -> Certificate:
    from viscert.invariance.certify import certify
    from viscert.invariance.methods import MethodName

    return certify(scenario, method=MethodName.INTERVAL)


class _Loop:
    """State of one CEGIS run: the cuts so far and the certifications spent."""

    def __init__(self, scenario: Scenario, box: tuple[float, float], certifier: CertifyFn):
        self.scenario = scenario
        self.lo = np.array([0.0, 0.0])
        self.hi = np.array(box, dtype=float)
        self.certifier = certifier
        self.rounds = 0
        self.memo: dict[tuple[float, float], Certificate] = {}
        self.cuts: Cuts = sample_cuts(scenario)
        self.rows = _normalised(self.cuts.rows)
        self._prune()

    def _prune(self) -> None:
        """Drop redundant cuts (exactly, by duality around an interior point)."""
        relaxed = tightest_per_direction(self.rows)
        for _ in range(8):
            found = _chebyshev(relaxed, self.lo, self.hi)
            if found is None:
                return  # no interior even for the relaxation: keep every row
            centre = found[0]
            violated = self.rows[self.rows[:, :2] @ centre >= self.rows[:, 2]]
            if len(violated) == 0:
                self.rows = nonredundant(self.rows, centre)
                return
            relaxed = np.vstack([relaxed, violated])

    def add_cut(self, cert: Certificate) -> bool:
        """Add the counterexample of a refuted certificate as a cut; False if none."""
        cx = cert.counterexample
        if cx is None:
            return False
        new = counterexample_cut(self.scenario, cx)
        self.cuts = self.cuts.extend(new)
        self.rows = np.vstack([self.rows, _normalised(new.rows)])
        return True

    def certify(self, k: FloatArray) -> Certificate:
        """Certify gains ``k`` (once: a repeated candidate reuses its certificate)."""
        key = (float(k[0]), float(k[1]))
        if key not in self.memo:
            self.rounds += 1
            gains = Gains(*key)
            self.memo[key] = self.certifier(dataclasses.replace(self.scenario, gains=gains))
        return self.memo[key]

    def centre(self) -> tuple[FloatArray, float] | None:
        """Chebyshev centre of the cut polygon and its radius (None: no interior)."""
        objective = np.array([0.0, 0.0, -1.0])
        res = solve_lp(
            objective,
            self.rows,
            self.lo,
            self.hi,
            extra_var=True,
            extra_coef=np.ones(len(self.rows)),
        )
        if res.status is not LPStatus.OPTIMAL or res.x is None or res.x[2] <= 0.0:
            return None
        return res.x[:2], float(res.x[2])

    def support(
        self, direction: FloatArray, lo: FloatArray | None = None, hi: FloatArray | None = None
    ) -> FloatArray | None:
        res = solve_lp(
            -direction,
            self.rows,
            self.lo if lo is None else lo,
            self.hi if hi is None else hi,
        )
        return res.x if res.status is LPStatus.OPTIMAL else None

    def certified_towards(
        self, target: Callable[[], FloatArray | None], inner: FloatArray
    ) -> CertifiedPoint | None:
        """Certify target() backed off towards ``inner``; cut and retry when refuted."""
        for backoff in BACKOFFS:
            for _ in range(MAX_CUT_ROUNDS):
                point = target()
                if point is None:
                    return None
                candidate = point + backoff * (inner - point)
                candidate = np.round(candidate, CANDIDATE_DECIMALS)
                cert = self.certify(candidate)
                if cert.verdict is Verdict.CERTIFIED:
                    return CertifiedPoint(float(candidate[0]), float(candidate[1]), cert.margin)
                if cert.verdict is Verdict.REFUTED and self.add_cut(cert):
                    continue
                break  # unknown: back off further
        return None


def _chebyshev(rows: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, float] | None:
    """Centre and radius of the largest disc in {rows} within the box (None: no interior)."""
    objective = np.array([0.0, 0.0, -1.0])
    res = solve_lp(objective, rows, lo, hi, extra_var=True, extra_coef=np.ones(len(rows)))
    if res.status is not LPStatus.OPTIMAL or res.x is None or res.x[2] <= 0.0:
        return None
    return res.x[:2], float(res.x[2])


def _normalised(rows: FloatArray) -> FloatArray:
    norm = np.hypot(rows[:, 0], rows[:, 1])
    keep = norm > GAIN_FREE_ATOL
    return rows[keep] / norm[keep, None]


def _gain_free_violation(cuts: Cuts) -> str:
    """Name a face where hdot >= 0 whatever the gains, if there is one."""
    rows = cuts.rows
    norm = np.hypot(rows[:, 0], rows[:, 1])
    bad = (norm <= GAIN_FREE_ATOL) & (rows[:, 2] <= 0.0)
    if np.any(bad):
        face = cuts.faces[int(np.flatnonzero(bad)[0])]
        return f"face {face}: hdot >= 0 there for every gain pair (it does not depend on the gains)"
    return ""


def _empty_reason(loop: _Loop) -> str:
    """Which face excludes every gain pair of the box (checked face by face)."""
    blamed = []
    for face in dict.fromkeys(loop.cuts.faces):
        rows = _normalised(loop.cuts.of_face(face))
        res = solve_lp(np.zeros(2), rows, loop.lo, loop.hi)
        if res.status is LPStatus.INFEASIBLE:
            blamed.append(face)
    if blamed:
        return "no gains in the box satisfy face " + ", ".join(blamed)
    return "the faces together leave no gains in the box"


def gain_region(
    scenario: Scenario,
    *,
    k1_max: float = DEFAULT_K1_MAX,
    k2_max: float = DEFAULT_K2_MAX,
    k2: float | None = None,
    directions: int = DEFAULT_DIRECTIONS,
    certifier: CertifyFn = default_certifier,
    progress: Callable[[str], None] | None = None,
) -> GainRegion:
    """The certified gain region of ``scenario``'s formation, leader bounds and law."""
    start = time.perf_counter()
    box = (float(k1_max), float(k2_max))
    loop = _Loop(scenario, box, certifier)
    say = progress or (lambda _msg: None)

    def result(points: list[CertifiedPoint], reason: str, **extra: float | None) -> GainRegion:
        hull = convex_hull(np.array([[p.k1, p.k2] for p in points])) if points else np.zeros((0, 2))
        halfplanes = edges_as_halfplanes(hull) if len(hull) >= 3 else np.zeros((0, 3))
        return GainRegion(
            vertices=tuple((float(a), float(b)) for a, b in hull),
            halfplanes=tuple((float(a1), float(a2), float(b)) for a1, a2, b in halfplanes),
            k2_min=extra.get("k2_min"),
            k2_min_lower=extra.get("k2_min_lower"),
            k1_min=extra.get("k1_min"),
            k1_min_lower=extra.get("k1_min_lower"),
            k2_query=k2,
            box=box,
            points=tuple(points),
            empty_reason=reason,
            rounds=loop.rounds,
            cuts=len(loop.cuts),
            seconds=time.perf_counter() - start,
            outer=_outer_polygon(loop),
        )

    reason = _gain_free_violation(loop.cuts)
    if reason:
        return result([], reason)
    found = loop.centre()
    if found is None:
        return result([], _empty_reason(loop))
    inner, _radius = found
    points: list[CertifiedPoint] = []

    # k2_min: the lowest k2 the cuts allow, then certified just above it.
    def lowest_k2() -> FloatArray | None:
        return loop.support(np.array([0.0, -1.0]))

    bottom = lowest_k2()
    k2_lower = None if bottom is None else float(bottom[1])
    say("k2_min")
    best = loop.certified_towards(lowest_k2, inner)
    if best is not None:
        points.append(best)

    k1_lower = k1_best = None
    if k2 is not None:
        lo = np.array([0.0, k2])
        hi = np.array([box[0], k2])

        def least_k1() -> FloatArray | None:
            return loop.support(np.array([-1.0, 0.0]), lo, hi)

        first = least_k1()
        if first is not None:
            k1_lower = float(first[0])
            right = np.array([box[0], k2])
            say(f"k1_min at k2 = {k2:g}")
            found_k1 = loop.certified_towards(least_k1, right)
            if found_k1 is not None:
                points.append(found_k1)
                k1_best = found_k1.k1

    aims = _directions(loop, directions)
    for j, direction in enumerate(aims):
        say(f"support point {j + 1}/{len(aims)}")
        point = loop.certified_towards(lambda d=direction: loop.support(d), inner)
        if point is not None:
            points.append(point)
    # The lower bounds come straight from the cuts (no solver tolerance in them): every
    # cut is a necessary condition, so no safe gain pair lies below them.
    outer = np.array(_outer_polygon(loop))
    k2_lower = float(np.min(outer[:, 1])) if len(outer) else None
    if k2 is not None:
        k1_lower = _least_k1_from_cuts(loop.cuts, k2)
    k2_best = min((p.k2 for p in points), default=None)
    reason = "" if points else "no candidate gain pair could be certified"
    return result(
        points,
        reason,
        k2_min=k2_best,
        k2_min_lower=k2_lower,
        k1_min=k1_best,
        k1_min_lower=k1_lower,
    )


def _directions(loop: _Loop, count: int) -> list[FloatArray]:
    """Evenly spread directions plus the outward normals of the cut polygon's edges.

    The normals aim the support points at the curved parts of the boundary, where evenly
    spread directions would all land on the same vertex.
    """
    aims = [
        np.array([math.cos(2.0 * math.pi * j / count), math.sin(2.0 * math.pi * j / count)])
        for j in range(max(count, 0))
    ]
    outer = np.array(_outer_polygon(loop))
    if len(outer) >= 3:
        normals = edges_as_halfplanes(outer)[:, :2]
        step = max(1, len(normals) // max(count, 1))
        aims.extend(normals[::step])
    return aims


def _least_k1_from_cuts(cuts: Cuts, k2: float) -> float | None:
    """max over cuts with c1 < 0 of (-b - c2 k2) / c1: the least k1 every cut allows."""
    c1, c2, rhs = cuts.rows[:, 0], cuts.rows[:, 1], cuts.rows[:, 2]
    blocked = (c1 >= 0.0) & (c2 * k2 > rhs)
    if np.any(blocked):
        return None  # no k1 >= 0 satisfies these cuts at this k2
    lower = (rhs[c1 < 0.0] - c2[c1 < 0.0] * k2) / c1[c1 < 0.0]
    return max(0.0, float(np.max(lower))) if len(lower) else 0.0


def _outer_polygon(loop: _Loop) -> tuple[tuple[float, float], ...]:
    from viscert.gains.polygon import box_polygon, intersect

    polygon = box_polygon((0.0, 0.0), (float(loop.hi[0]), float(loop.hi[1])))
    rows = tightest_per_direction(loop.rows)
    poly = intersect(polygon, rows)
    return tuple((float(a), float(b)) for a, b in poly)
