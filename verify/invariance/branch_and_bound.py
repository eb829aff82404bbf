"""Sound interval branch and bound of the robust margin over each face of dK.

A box of a face is *proved* when an upper bound of max hdot over the box and the leader
set is < 0, and *refutes* the face when a point in it has hdot > 0 STRICTLY under an
admissible leader input, proved with arb (:mod:`viscert.invariance.refutation`). A point
where hdot = 0 cannot be excluded only touches (13), which is sufficient, not necessary:
the face is then UNKNOWN with that reason, and the search goes on for at most
:data:`TOUCH_EXTRA_BOXES` boxes looking for a strict refutation elsewhere.
The search runs on float64 intervals with outward rounding, all open boxes in one
vectorised batch; every box it proves is then re-proved with python-flint arb
(:mod:`viscert.arithmetic.arb`) before the face is called certified. Boxes the arb pass
cannot prove are split and searched again; a face is never certified on floats alone. The
re-check accepts a box's cheaper arb form (the natural one, or the first pass of the full
one) once it is < 0 and <= the largest float bound of the round: the face's margin, the
largest arb bound, then stays where the float search put it.

Singular points are left to the arithmetic: division by an interval containing 0 is
infinite, so boxes at rho = 0 or at the fixed law's field centre never prove. Boxes whose
enclosure is not finite stop splitting at :data:`SINGULAR_MIN_WIDTH` (they are reported,
or refute the face if a point in them does), so a singularity cannot eat the budget.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from viscert.arithmetic.arb import float_upper
from viscert.arithmetic.interval import Interval
from viscert.invariance.certificate import FaceResult, Verdict
from viscert.invariance.margin_enclosure import (
    FacePrograms,
    arb_upper,
    enclose_float_forms,
    model_programs,
)
from viscert.invariance.refutation import (
    NOT_NECESSARY,
    PointProof,
    clip_to_face,
    prove_point,
    strict_counterexample,
    touch_reason,
)
from viscert.invariance.robust import robust_margin
from viscert.models.numeric_forms import FaceModel, scenario_vector
from viscert.models.parameters import LeaderBounds, Scenario

#: The arithmetic every interval certificate names.
ARITHMETIC = (
    "float64 intervals with outward rounding (search) "
    "+ arb ball re-check of every proved box (python-flint)"
)
METHOD = "interval branch and bound"
DEFAULT_MAX_BOXES = 200_000
#: Smallest box side, as a fraction of the face's extent in that coordinate.
DEFAULT_MIN_WIDTH = 1e-6
#: A proved box is split further while its upper bound exceeds the best point value by
#: more than this, so that ``margin`` is within it of max hdot (in the units of hdot).
DEFAULT_MARGIN_TOL = 1e-2
#: Boxes whose enclosure is infinite or NaN stop splitting at this (scaled) side.
SINGULAR_MIN_WIDTH = 1e-3
#: Rounds of "arb rejected a float-proved box: split it and search again".
MAX_RECHECK_ROUNDS = 6
#: How many unresolved boxes a FaceResult lists (the note gives the count and the hull).
MAX_REPORTED_BOXES = 32
#: Boxes still searched, after a point with hdot = 0 was found, for a strict refutation.
TOUCH_EXTRA_BOXES = 20_000
#: Candidate points (largest float margin first) re-checked in arb per batch.
ARB_CANDIDATES = 4
#: Boxes a face's search uses before the second-order form joins (on boxes whose parent was
#: proved): a face decided in a few boxes (the line-of-sight law's) does not pay for it;
#: measured on issue 13's scenarios with tests/bench/bench_interval.py.
SECOND_ORDER_AFTER = 32


class UnresolvedReason(enum.StrEnum):
    """Why a box is left undecided (the ``reason`` of each unresolved box in the JSON)."""

    #: The face's box budget ran out before the box was searched.
    BUDGET = "budget"
    #: Finite enclosure, neither proved nor refuted at the smallest box side.
    MIN_WIDTH = "min_width"
    #: Infinite or NaN enclosure (r -> 0, the fixed law's field centre) at SINGULAR_MIN_WIDTH.
    SINGULAR = "singular"
    #: Proved in float64 but not by the arb re-check within MAX_RECHECK_ROUNDS.
    ARB = "arb"


#: Short names of the members, as ``_Search._leave`` takes them (a ``str``: members are).
BUDGET = UnresolvedReason.BUDGET
MIN_WIDTH = UnresolvedReason.MIN_WIDTH
SINGULAR = UnresolvedReason.SINGULAR
ARB = UnresolvedReason.ARB


@dataclass
class _Search:
    """Mutable state of one face's search (local to :func:`bound_face`)."""

    model: FaceModel
    programs: FacePrograms
    #: ``programs`` without the second-order form (for boxes not yet proved in floats).
    first: FacePrograms
    scenario: tuple[float, ...]
    gains: tuple[float, float, float, float]
    leader: LeaderBounds
    scale: np.ndarray
    min_width: float
    margin_tol: float
    budget: int
    progress: Callable[[int], None] | None
    boxes: int = 0
    #: The largest float lower bound of the margin at a point seen so far.
    best: float = -math.inf
    #: The first point where hdot = 0 could not be excluded (None: none seen).
    touch: PointProof | None = None
    #: Float-proved boxes (lo, hi, float upper bound, float upper bound of the natural form
    #: alone), awaiting the arb re-check.
    #: ... and whether the second-order form took part (the re-check then runs it too).
    proved: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = field(
        default_factory=list
    )
    unresolved: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, str]] = field(
        default_factory=list
    )

    def search(self, lo: np.ndarray, hi: np.ndarray) -> PointProof | None:
        """Branch and bound from the boxes [lo, hi]; return a strict refutation or None.

        A box whose parent was proved in floats (split only for the margin tolerance) is
        enclosed with the second-order form too, once the face has used
        :data:`SECOND_ORDER_AFTER` boxes; any other with the first-order forms, which cost
        less per box where the second order rarely decides.
        """
        tighten = np.zeros(lo.shape[0], dtype=bool)
        while lo.shape[0]:
            room = self.budget - self.boxes
            if room <= 0:
                self._leave(
                    lo,
                    hi,
                    np.full(lo.shape[0], math.inf),
                    np.full(lo.shape[0], -math.inf),
                    BUDGET,
                )
                return None
            if lo.shape[0] > room:
                self._leave(
                    lo[room:],
                    hi[room:],
                    np.full(lo.shape[0] - room, math.inf),
                    np.full(lo.shape[0] - room, -math.inf),
                    BUDGET,
                )
                lo, hi, tighten = lo[:room], hi[:room], tighten[:room]
            enclosure, at_mid, natural_hi = self._enclose(lo, hi, tighten)
            self.boxes += lo.shape[0]
            if self.progress is not None:
                self.progress(self.boxes)
            refuting = self._refute(0.5 * (lo + hi), at_mid.lo)
            if refuting is not None:
                return refuting
            self.best = max(self.best, float(np.max(at_mid.lo)), self._corner_best(lo, hi))
            width = np.max((hi - lo) / self.scale, axis=1)
            # Proved; split further while the bound is loose, to report a tight margin.
            proved = (enclosure.hi < 0.0) & (
                (enclosure.hi <= self.best + self.margin_tol) | (width < self.min_width)
            )
            self.proved.append(
                (lo[proved], hi[proved], enclosure.hi[proved], natural_hi[proved], tighten[proved])
            )
            finite = np.isfinite(enclosure.lo) & np.isfinite(enclosure.hi)
            stop = ~proved & ((width < self.min_width) | (~finite & (width < SINGULAR_MIN_WIDTH)))
            for mask, reason in ((stop & finite, MIN_WIDTH), (stop & ~finite, SINGULAR)):
                if np.any(mask):
                    self._leave(lo[mask], hi[mask], enclosure.hi[mask], enclosure.lo[mask], reason)
            go = ~proved & ~stop
            # both halves of each box proved in floats, once the face has used a few boxes
            proved_parent = (enclosure.hi[go] < 0.0) & (self.boxes >= SECOND_ORDER_AFTER)
            tighten = np.concatenate([proved_parent] * 2)
            lo, hi = _split(lo[go], hi[go], self.scale)
        return None

    def _enclose(
        self, lo: np.ndarray, hi: np.ndarray, tighten: np.ndarray
    ) -> tuple[Interval, Interval, np.ndarray]:
        """:func:`enclose_float_forms`: the full programs on the ``tighten`` rows, the
        first-order ones on the others (one pass each)."""
        if np.all(tighten) or self.first is self.programs:
            return enclose_float_forms(self.programs, lo, hi, self.scenario, self.gains)
        if not np.any(tighten):
            return enclose_float_forms(self.first, lo, hi, self.scenario, self.gains)
        out_lo, out_hi = np.empty(lo.shape[0]), np.empty(lo.shape[0])
        mid_lo, mid_hi, natural = (
            np.empty_like(out_lo),
            np.empty_like(out_lo),
            np.empty_like(out_lo),
        )
        for rows, programs in ((tighten, self.programs), (~tighten, self.first)):
            enclosure, at_mid, nat = enclose_float_forms(
                programs, lo[rows], hi[rows], self.scenario, self.gains
            )
            out_lo[rows], out_hi[rows] = enclosure.lo, enclosure.hi
            mid_lo[rows], mid_hi[rows], natural[rows] = at_mid.lo, at_mid.hi, nat
        return Interval(out_lo, out_hi), Interval(mid_lo, mid_hi), natural

    def _corner_best(self, lo: np.ndarray, hi: np.ndarray) -> float:
        """The largest float margin at a box corner: a fast estimate of max hdot."""
        values = _corner_margins(self, _corners(lo, hi))
        return float(np.max(values)) if values.size else -math.inf

    def _refute(self, points: np.ndarray, lower: np.ndarray) -> PointProof | None:
        """The best point whose float margin is >= 0, if arb proves hdot > 0 there.

        A candidate where arb cannot exclude hdot = 0 is kept as :attr:`touch` (the first
        one) and caps the remaining budget at :data:`TOUCH_EXTRA_BOXES`.
        """
        candidates = np.flatnonzero(lower >= 0.0)
        for i in candidates[np.argsort(-lower[candidates])][:ARB_CANDIDATES]:
            on_face = clip_to_face(self.model.face, points[i], self.scenario)
            if on_face is None:
                continue
            proof = prove_point(
                self.programs,
                on_face,
                self.scenario,
                self.gains[0],
                self.gains[1],
                self.leader,
            )
            if proof.refutes:
                return proof
            if proof.touches and self.touch is None:
                self.touch = proof
                self.budget = min(self.budget, self.boxes + TOUCH_EXTRA_BOXES)
        return None

    def recheck(self) -> tuple[float, int, list[tuple[np.ndarray, np.ndarray]]]:
        """Re-prove every float-proved box with arb: (max proved upper bound, count, failures)."""
        margin, count, failed = -math.inf, 0, []
        # Any arb bound up to the largest float bound of the round leaves the face's margin
        # where the float search put it: the cheaper forms are accepted up to there.
        uppers = [float(np.max(p[2])) for p in self.proved if p[2].size]
        accept = min(max(uppers, default=0.0), 0.0)
        for lo, hi, _, natural, second in self.proved:
            for b_lo, b_hi, b_nat, b_second in zip(lo, hi, natural, second, strict=True):
                bound = arb_upper(
                    self.programs if b_second else self.first,
                    b_lo,
                    b_hi,
                    self.scenario,
                    self.gains,
                    accept=accept,
                    # the natural form failed in floats: it (almost) surely fails in arb too
                    natural_first=bool(b_nat < 0.0 and b_nat <= accept),
                )
                count += 1
                if bound < 0:
                    margin = max(margin, float_upper(bound))
                else:
                    failed.append((b_lo, b_hi))
        self.proved = []
        return margin, count, failed

    def _leave(
        self, lo: np.ndarray, hi: np.ndarray, upper: np.ndarray, lower: np.ndarray, reason: str
    ) -> None:
        self.unresolved.append((lo, hi, upper, lower, reason))


def _split(lo: np.ndarray, hi: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bisect every box along its widest scaled coordinate."""
    if lo.shape[0] == 0:
        return lo, hi
    axis = np.argmax((hi - lo) / scale, axis=1)
    rows = np.arange(lo.shape[0])
    cut = 0.5 * (lo[rows, axis] + hi[rows, axis])
    left_hi, right_lo = hi.copy(), lo.copy()
    left_hi[rows, axis] = cut
    right_lo[rows, axis] = cut
    return np.concatenate([lo, right_lo]), np.concatenate([left_hi, hi])


def bound_face(
    model: FaceModel,
    scenario: Scenario,
    *,
    max_boxes: int = DEFAULT_MAX_BOXES,
    min_width: float = DEFAULT_MIN_WIDTH,
    margin_tol: float = DEFAULT_MARGIN_TOL,
    progress: Callable[[int], None] | None = None,
    quantity: str = "hdot",
    why: str = NOT_NECESSARY,
) -> FaceResult:
    """Certify, refute or leave undecided max hdot < 0 over ``model``'s face; sound.

    CERTIFIED: every box has an arb-proved upper bound < 0 (``margin`` is the largest,
    within about ``margin_tol`` of max hdot unless boxes reached ``min_width``).
    REFUTED: a point and a leader vertex with arb-proved hdot > 0 (``margin`` is its float
    value, the counterexample carries the proved lower bound).
    UNKNOWN: boxes below ``min_width`` (scaled by the face extent), singular boxes or the
    ``max_boxes`` budget; they are listed in ``unresolved``. A point where hdot = 0 could
    not be excluded is named in ``touch`` (and the note), as "``quantity`` = 0 ...: ``why``"
    (another region, such as an actuator limit, names its own quantity).
    """
    if max_boxes < 1 or not 0.0 < min_width < 1.0:
        raise ValueError(
            f"max_boxes, min_width: got {max_boxes}, {min_width}, expected >= 1, (0, 1)"
        )
    start = time.perf_counter()
    bounds = np.array(model.bounds(scenario), dtype=np.float64)
    extent = bounds[:, 1] - bounds[:, 0]
    leader = scenario.leader
    gains = (scenario.gains.k1, scenario.gains.k2, leader.u_LM, leader.w_LM)
    programs = model_programs(model, leader.forward_only)
    search = _Search(
        model=model,
        programs=programs,
        first=programs.first_order(),
        scenario=scenario_vector(scenario),
        gains=gains,
        leader=leader,
        scale=np.where(extent > 0.0, extent, 1.0),
        min_width=min_width,
        margin_tol=margin_tol,
        budget=max_boxes,
        progress=progress,
    )
    lo, hi = bounds[None, :, 0].copy(), bounds[None, :, 1].copy()
    margin, rechecked = -math.inf, 0
    for _ in range(MAX_RECHECK_ROUNDS):
        refuting = search.search(lo, hi)
        if refuting is None:
            refuting = _refute_corners(search)
        if refuting is not None:
            return _refuted(model, scenario, refuting, search, time.perf_counter() - start)
        if search.unresolved:
            break
        round_margin, count, failed = search.recheck()
        margin, rechecked = max(margin, round_margin), rechecked + count
        if not failed:
            return _result(
                model, Verdict.CERTIFIED, margin, search, start, f"arb re-checked {rechecked} boxes"
            )
        lo, hi = _split(
            np.array([f[0] for f in failed]), np.array([f[1] for f in failed]), search.scale
        )
    else:
        search._leave(lo, hi, np.full(lo.shape[0], math.inf), np.full(lo.shape[0], -math.inf), ARB)
    return _unknown(model, search, start, quantity, why)


def _corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Every corner of every box, stacked (2^d n x d)."""
    d = lo.shape[1]
    masks = [np.array([(c >> j) & 1 for j in range(d)], dtype=bool) for c in range(2**d)]
    return np.concatenate([np.where(m, hi, lo) for m in masks])


def _corner_margins(search: _Search, points: np.ndarray) -> np.ndarray:
    """Float robust margin at ``points``; -inf where it is not finite."""
    with np.errstate(all="ignore"):
        parts = search.model.parts(*points.T, *search.scenario)
        values = robust_margin(parts, search.gains[0], search.gains[1], search.leader)
    return np.where(np.isfinite(values), values, -math.inf)


def _refute_corners(search: _Search) -> PointProof | None:
    """Try the corners of the unresolved boxes (the "best corner" refutation)."""
    if not search.unresolved:
        return None
    lo = np.concatenate([u[0] for u in search.unresolved])
    hi = np.concatenate([u[1] for u in search.unresolved])
    corners = _corners(lo, hi)
    return search._refute(corners, _corner_margins(search, corners))


def _result(
    model: FaceModel,
    verdict: Verdict,
    margin: float,
    search: _Search,
    start: float,
    note: str,
    **extra: Any,
) -> FaceResult:
    return FaceResult(
        name=model.name,
        constraint=model.constraint,
        verdict=verdict,
        margin=margin,
        boxes=search.boxes,
        seconds=time.perf_counter() - start,
        note=note,
        **extra,
    )


def _refuted(
    model: FaceModel, scenario: Scenario, proof: PointProof, search: _Search, seconds: float
) -> FaceResult:
    counterexample = strict_counterexample(model, scenario, proof)
    coords = ", ".join(f"{v}={c:.17g}" for v, c in zip(model.free_names, proof.free, strict=True))
    return FaceResult(
        name=model.name,
        constraint=model.constraint,
        verdict=Verdict.REFUTED,
        margin=counterexample.hdot,
        boxes=search.boxes,
        seconds=seconds,
        counterexample=counterexample,
        note=f"hdot >= {proof.lower:.6g} > 0 proved with arb at {coords}",
    )


def _unknown(
    model: FaceModel, search: _Search, start: float, quantity: str, why: str
) -> FaceResult:
    names = list(model.free_names)
    rows = []
    for lo, hi, upper, lower, reason in search.unresolved:
        for i in range(lo.shape[0]):
            rows.append((float(upper[i]), float(lower[i]), lo[i], hi[i], reason))
    rows.sort(key=lambda r: -r[0] if not math.isnan(r[0]) else -math.inf)
    reported = tuple(
        {
            **{n: [float(a), float(b)] for n, a, b in zip(names, b_lo, b_hi, strict=True)},
            "upper": upper if math.isfinite(upper) else None,
            "lower": lower if math.isfinite(lower) else None,
            "reason": str(reason),
        }
        for upper, lower, b_lo, b_hi, reason in rows[:MAX_REPORTED_BOXES]
    )
    all_lo = np.min(np.stack([r[2] for r in rows]), axis=0)
    all_hi = np.max(np.stack([r[3] for r in rows]), axis=0)
    span = ", ".join(
        f"{n} in [{a:.6g}, {b:.6g}]" for n, a, b in zip(names, all_lo, all_hi, strict=True)
    )
    reasons = sorted({r[4] for r in rows})
    note = (
        f"{len(rows)} unresolved boxes ({', '.join(reasons)}) within {span}; "
        "the rest is proved in float64 only (arb re-check runs before certifying)"
    )
    touch = (
        ""
        if search.touch is None
        else touch_reason(model.name, names, search.touch, quantity=quantity, why=why)
    )
    if touch:
        note = f"{touch}; {note}"
    worst = max(r[0] for r in rows)
    return _result(
        model, Verdict.UNKNOWN, worst, search, start, note, unresolved=reported, touch=touch
    )
