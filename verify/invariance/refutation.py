"""Strict refutation: a boundary point refutes (13) only if hdot > 0 there, proved in arb.

(13) asks hdot_k < 0 on dK; it is sufficient for the invariance of K (Nagumo), not
necessary. A point with hdot_k = 0 is therefore *not* a counterexample: the trajectory can
slide along the boundary and stay in K (the line-of-sight side face with k2 = w_LM / alpha
is such a case). Only hdot_k > 0 STRICTLY, at a boundary point and for one admissible
leader input, proves that visibility is lost (the state leaves K at once).

:func:`prove_point` decides that sign soundly: the affine parts (c0, c1, c2, b_u, b_w) are
evaluated by the generated interval program (one sympy source) on python-flint arb balls
at the exact values of the float inputs -- the face point and every Scenario field are
binary floats, exact in arb -- and hdot at the worst leader vertex is enclosed in a ball.
The point refutes iff the ball's lower bound is > 0; a ball that contains 0 after every
precision of :data:`REFUTATION_PRECISIONS` is "hdot = 0 within arb precision" (UNKNOWN).

The searches cover each face with bounds widened a few ulps *outward* (sound for proofs,
:meth:`viscert.models.numeric.FaceModel.bounds`), so a candidate may lie just off the
face, where it proves nothing. :func:`clip_to_face` first moves it onto the face, inside
bounds rounded *inward* from their arb enclosures.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np
from flint import arb, ctx
from viscert.arithmetic.arb import ArbInterval, ArbIntervals, arb_point, float_lower, float_upper
from viscert.arithmetic.interval_codegen import Program, compile_program, run
from viscert.invariance.certificate import Counterexample
from viscert.invariance.margin_enclosure import FacePrograms
from viscert.models.numeric_forms import (
    FaceModel,
    FloatArray,
    polar_to_cartesian,
    scenario_vector,
)
from viscert.models.parameters import LeaderBounds, Scenario

if TYPE_CHECKING:  # the symbolic face: only where a point is moved onto it (refutations)
    from viscert.models.visibility import Face

#: Working precisions [bits] tried in turn until the sign of hdot is decided.
REFUTATION_PRECISIONS = (64, 256)
#: The arithmetic a strict refutation names.
REFUTATION_ARITHMETIC = "arb ball of hdot at the exact float point and inputs (python-flint)"
#: Widest ball around 0 read as "hdot = 0 within arb precision" (units of hdot); a wider
#: one (near a singularity) is undecided, not a touch. Far above arb's radius at 64 bits
#: (~1e-19 relative), far below any margin a design is certified with.
TOUCH_WIDTH = 1e-12
#: Why a point with hdot = 0 is reported as UNKNOWN, not REFUTED (the issue's wording).
NOT_NECESSARY = "(13) is sufficient, not necessary"


@dataclass(frozen=True)
class PointProof:
    """The arb enclosure [lower, upper] of hdot at one face point under one leader input.

    ``lower`` and ``upper`` are floats rounded outward from the ball; NaN never refutes.
    """

    free: tuple[float, ...]
    v_L: tuple[float, float]
    lower: float
    upper: float
    precision: int

    @property
    def refutes(self) -> bool:
        """hdot > 0 proved: K is left from this point under ``v_L``."""
        return self.lower > 0.0

    @property
    def touches(self) -> bool:
        """hdot = 0 within arb precision: a tight finite ball around 0 (the point only
        touches (13)). A wide or non-finite ball (a singular point) is merely undecided."""
        return (
            self.lower <= 0.0 <= self.upper
            and math.isfinite(self.lower)
            and math.isfinite(self.upper)
            and self.upper - self.lower <= TOUCH_WIDTH
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "hdot_lower": _finite(self.lower),
            "hdot_upper": _finite(self.upper),
            "arithmetic": f"{REFUTATION_ARITHMETIC}, {self.precision} bits",
        }


@cache
def _bounds_program(face: Face) -> Program:
    from viscert.models import symbols as s

    flat = [bound for _, lo, hi in face.free for bound in (lo, hi)]
    return compile_program(flat, s.SCENARIO)


def inner_bounds(face: Face, scenario: Sequence[float]) -> tuple[tuple[float, float], ...]:
    """Float (lo, hi) of every free coordinate, rounded inward: every such point is on the
    face exactly (lo > hi: no float point is provably inside)."""
    with ctx.workprec(REFUTATION_PRECISIONS[0]):
        values, _ = run(_bounds_program(face), ArbIntervals, [arb_point(v) for v in scenario])
    return tuple(
        (float_upper(values[2 * i].hi), float_lower(values[2 * i + 1].lo))
        for i in range(len(face.free))
    )


def clip_to_face(
    face: Face, free: Sequence[float] | FloatArray, scenario: Sequence[float]
) -> tuple[float, ...] | None:
    """``free`` moved onto the face (inside :func:`inner_bounds`); None if that is empty."""
    out = []
    for value, (lo, hi) in zip(free, inner_bounds(face, scenario), strict=True):
        if not lo <= hi:
            return None
        out.append(min(max(float(value), lo), hi))
    return tuple(out)


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def prove_point(
    programs: FacePrograms,
    free: Sequence[float],
    scenario: Sequence[float],
    k1: float,
    k2: float,
    leader: LeaderBounds,
) -> PointProof:
    """The arb enclosure of hdot at ``free`` under the worst leader vertex; sound.

    The vertex is chosen from the sign of b_u, b_w at the point (as
    :func:`viscert.invariance.robust.worst_input`); where a ball of b contains 0 both
    vertices give the same hdot up to the ball, so either is enclosed soundly.
    """
    point = tuple(float(v) for v in free)
    for bits in REFUTATION_PRECISIONS[:-1]:
        proof = _at_precision(programs, point, scenario, k1, k2, leader, bits)
        if proof.refutes or proof.upper < 0.0:
            return proof
    return _at_precision(programs, point, scenario, k1, k2, leader, REFUTATION_PRECISIONS[-1])


def _at_precision(
    programs: FacePrograms,
    point: tuple[float, ...],
    scenario: Sequence[float],
    k1: float,
    k2: float,
    leader: LeaderBounds,
    bits: int,
) -> PointProof:
    with ctx.workprec(bits):
        inputs = [arb_point(v) for v in (*point, *scenario)]
        (c0, c1, c2, b_u, b_w), _ = run(programs.parts, ArbIntervals, inputs)
        u_L = _vertex(b_u, leader.u_LM, 0.0 if leader.forward_only else -leader.u_LM)
        w_L = _vertex(b_w, leader.w_LM, -leader.w_LM)
        terms = ((c0, 1.0), (c1, k1), (c2, k2), (b_u, u_L), (b_w, w_L))
        hdot = ArbInterval(arb(0), arb(0))
        for part, weight in terms:
            hdot = ArbIntervals.add(hdot, ArbIntervals.mul(part, arb_point(weight)))
    lower = float_lower(hdot.lo) if hdot.lo.is_finite() else -math.inf
    upper = float_upper(hdot.hi)
    if not (hdot.lo <= hdot.hi):  # NaN somewhere: nothing is decided
        lower, upper = -math.inf, math.inf
    # + 0.0 turns -0.0 into 0.0 (a ball [0, 0] reads "hdot in [0, 0]").
    return PointProof(point, (u_L, w_L), lower + 0.0, upper + 0.0, bits)


def _vertex(b: ArbInterval, high: float, low: float) -> float:
    """The leader bound maximising b * input: ``high`` unless b is (mostly) negative."""
    mid = 0.5 * (float(b.lo.mid()) + float(b.hi.mid()))
    return low if mid < 0.0 else high


def touch_reason(
    face: str,
    names: Sequence[str],
    proof: PointProof,
    *,
    quantity: str = "hdot",
    why: str = NOT_NECESSARY,
) -> str:
    """The UNKNOWN reason of a point where ``quantity`` = 0 could not be excluded."""
    coords = ", ".join(f"{n}={v:.17g}" for n, v in zip(names, proof.free, strict=True))
    return (
        f"{quantity} = 0 within arb precision at {face} ({coords}), v_L = {list(proof.v_L)}, "
        f"{quantity} in [{proof.lower:.3g}, {proof.upper:.3g}]: {why}"
    )


def strict_counterexample(
    model: FaceModel, scenario: Scenario, proof: PointProof
) -> Counterexample:
    """The counterexample of a strict refutation: q, the proved v_L and hdot's ball."""
    x = np.asarray(proof.free, dtype=np.float64)
    state = model.point(x, scenario)
    q = polar_to_cartesian(
        np.float64(state["rho"]), np.float64(state["theta"]), np.float64(state["phi"])
    )
    parts = model.parts(*x, *scenario_vector(scenario))
    k1, k2 = scenario.gains.k1, scenario.gains.k2
    u_L, w_L = proof.v_L
    c0, c1, c2, b_u, b_w = (float(p) for p in parts)
    hdot = c0 + k1 * c1 + k2 * c2 + b_u * u_L + b_w * w_L
    return Counterexample(
        face=model.name,
        constraint=model.constraint,
        q=(float(q[0]), float(q[1]), float(q[2])),
        v_L=(float(u_L), float(w_L)),
        hdot=float(hdot),
        hdot_lower=proof.lower,
        hdot_upper=proof.upper,
        face_point=tuple(zip(model.free_names, proof.free, strict=True)),
        proof=str(proof.to_json()["arithmetic"]),
    )
