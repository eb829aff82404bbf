"""Certify the ultimate set U of the follower (the true version of Theorem 1's ball).

A candidate (phi_u, e_u) is found by sampling (fast, not a proof); then every face of U
and every attraction shell (viscert.models.ultimate) is proved with the same sound interval
branch-and-bound as K. Only then is eps_r = e_u reported as certified.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np
from viscert.invariance.certificate import FaceResult, Verdict
from viscert.invariance.robust import robust_margin
from viscert.models import symbols as s
from viscert.models.codegen import to_numpy
from viscert.models.lie import face_split
from viscert.models.numeric import face_model, scenario_vector
from viscert.models.parameters import LawKind, Scenario
from viscert.models.ultimate import attraction_shells, e_u_sym, phi_u_sym, ultimate_faces
from viscert.models.visibility import Face

#: Grid per axis of the sampled search.
SEARCH_GRID = 24
#: Bisection steps of the sampled search.
SEARCH_STEPS = 40
#: Inflations (of phi_u, then of the e_u needed for that phi_u) tried in order. e_u gets
#: more room than phi_u: the attraction shells start at U's range faces, where the rate is
#: about (inflation - 1) e_u k1 cos(phi_u), and a thin margin costs many boxes there.
INFLATIONS: tuple[tuple[float, float], ...] = ((1.02, 1.1), (1.05, 1.3), (1.2, 1.7), (1.5, 2.5))
#: Laws whose ultimate set is the (phi, e) box around the line of sight.
SUPPORTED = (LawKind.LOS, LawKind.LOS_MEASURED)
#: The sampled candidate's e_u search stops this fraction short of the room between the
#: collision circle and the front face (a box touching them is not inside K).
CANDIDATE_INSET = 1e-9
#: The candidate's (phi_u, e_u) iteration has converged when both move by less than this
#: fraction of alpha and of the room.
FIXED_POINT_RTOL = 1e-9
#: The inflated boxes that are certified stay this fraction inside alpha and the range room,
#: so U lies strictly inside K (the certificate itself comes from bound_face on U's faces).
ROOM_INSET = 1e-6


@dataclass(frozen=True)
class UltimateSet:
    """The certified box |phi| <= phi_u, |rho - r_d| <= e_u, or why there is none."""

    verdict: Verdict
    phi_u: float | None
    e_u: float | None
    eps_r: float | None
    eps_r_paper: float
    faces: tuple[FaceResult, ...]
    reason: str = ""


def paper_eps_r(scenario: Scenario) -> float:
    """Theorem 1 as printed: w_LM / sqrt(k1 k2) (dimensionally a rate ratio, not a length)."""
    return scenario.leader.w_LM / math.sqrt(scenario.gains.k1 * scenario.gains.k2)


@cache
def _symbolic(
    kind: LawKind,
) -> tuple[tuple[Face, Callable[..., tuple], Callable[..., tuple]], ...]:
    """Per face or shell: the face, its parts and its coordinate bounds (lo0, hi0, ...) as
    generated numpy functions (the bounds of (scenario..., phi_u, e_u): evaluating them by
    sympy's subs was a third of the candidate search)."""
    faces = ultimate_faces(phi_u_sym, e_u_sym) + attraction_shells(phi_u_sym, e_u_sym)
    out = []
    for face in faces:
        constants = (*s.SCENARIO, phi_u_sym, e_u_sym)
        args = (*(v for v, _, _ in face.free), *constants)
        flat = [bound for _, lo, hi in face.free for bound in (lo, hi)]
        out.append(
            (face, to_numpy(face_split(kind, face).parts(), args), to_numpy(flat, constants))
        )
    return tuple(out)


def _sampled_worst(scenario: Scenario, phi_u: float, e_u: float, names: tuple[str, ...]) -> float:
    """Largest sampled worst-case rate on the named faces/shells (a falsifier)."""
    constants = scenario_vector(scenario)
    worst = -math.inf
    for face, parts_fn, bounds_fn in _symbolic(scenario.law.kind):
        if not face.name.startswith(names):
            continue
        bounds = bounds_fn(*constants, phi_u, e_u)
        axes = [
            np.linspace(float(bounds[2 * i]), float(bounds[2 * i + 1]), SEARCH_GRID)
            for i in range(len(face.free))
        ]
        mesh = [m.ravel() for m in np.meshgrid(*axes, indexing="ij")]
        parts = parts_fn(*mesh, *constants, phi_u, e_u)
        margin = robust_margin(parts, scenario.gains.k1, scenario.gains.k2, scenario.leader)
        worst = max(worst, float(np.nanmax(margin)))
    return worst


def _bisect_smallest(ok: Callable[[float], bool], hi: float) -> float | None:
    """Smallest x in (0, hi] with ok(x), assuming ok is monotone (False below, True above)."""
    if not ok(hi):
        return None
    lo = 0.0
    for _ in range(SEARCH_STEPS):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


def candidate(scenario: Scenario) -> tuple[float, float] | None:
    """A sampled (phi_u, e_u) whose faces look invariant (not a proof)."""
    alpha = scenario.sensor.alpha
    r_d, r_0 = scenario.formation.r_d, scenario.formation.r_0
    e_max = min(r_d - 2 * r_0, scenario.sensor.front_distance - r_d) * (1 - CANDIDATE_INSET)
    if e_max <= 0.0:
        return None
    phi_u, e_u = alpha, e_max
    for _ in range(6):
        new_phi = _bisect_smallest(
            lambda p, e=e_u: _sampled_worst(scenario, p, e, ("U:phi",)) < 0.0, alpha
        )
        if new_phi is None:
            return None
        new_e = _bisect_smallest(
            lambda e, p=new_phi: _sampled_worst(scenario, p, e, ("U:e",)) < 0.0, e_max
        )
        if new_e is None:
            return None
        done = (
            abs(new_phi - phi_u) <= FIXED_POINT_RTOL * alpha
            and abs(new_e - e_u) <= FIXED_POINT_RTOL * e_max
        )
        phi_u, e_u = new_phi, new_e
        if done:
            break
    return phi_u, e_u


def certify_ultimate(
    scenario: Scenario, *, max_boxes: int = 200_000, progress: Callable[[str], None] | None = None
) -> UltimateSet:
    """Find and certify U for ``scenario``; UNKNOWN when no candidate can be proved."""
    from viscert.invariance.branch_and_bound import bound_face

    eps_paper = paper_eps_r(scenario)
    if scenario.law.kind not in SUPPORTED:
        reason = f"law {scenario.law.kind.value}: no ultimate-set template (only los, los-measured)"
        return UltimateSet(Verdict.UNKNOWN, None, None, None, eps_paper, (), reason)
    if not scenario.include_collision or scenario.footprint is not None:
        # The attraction shells fill the paper's K with its collision face (2 r_0 <= rho <=
        # D / cos(phi), |phi| <= alpha): they say nothing about states outside it.
        reason = (
            "the attraction proof covers the paper's K with the collision face only "
            "(2 r_0 <= rho <= L_s cos(alpha) / cos(phi)), not this K"
        )
        return UltimateSet(Verdict.UNKNOWN, None, None, None, eps_paper, (), reason)
    found = candidate(scenario)
    if found is None:
        return UltimateSet(
            Verdict.UNKNOWN, None, None, None, eps_paper, (), "no invariant (phi, e) box inside K"
        )
    alpha = scenario.sensor.alpha
    r_d, r_0 = scenario.formation.r_d, scenario.formation.r_0
    e_room = min(r_d - 2 * r_0, scenario.sensor.front_distance - r_d) * (1 - ROOM_INSET)

    def prove(faces: tuple[Face, ...], results: dict[int, FaceResult], order: list[int]) -> bool:
        """Bound the faces of ``order`` not in ``results`` yet; False at the first one not
        proved (the rest are left)."""
        for i in order:
            if i in results:
                continue
            if progress:
                progress(f"ultimate set: {faces[i].name}")
            # Only the sign matters here: no refinement towards a tight margin.
            model = face_model(scenario.law.kind, faces[i])
            results[i] = bound_face(model, scenario, max_boxes=max_boxes, margin_tol=math.inf)
            if results[i].verdict is not Verdict.CERTIFIED:
                return False
        return True

    # The first face not proved ends a trial, and the attraction shells (the faces that fail
    # first) go first: a failed trial derives one or two faces, not all eight (seconds of
    # sympy each on a cold cache). What is returned is what bounding every face in order
    # gives: a proved trial has them all; the reported failed trial is completed.
    trial: tuple[tuple[Face, ...], dict[int, FaceResult]] | None = None
    for phi_inflation, e_inflation in INFLATIONS:
        # The range faces get worse as phi_u grows (cos(phi) shrinks), so e_u is searched
        # again for the inflated phi_u before it is inflated itself.
        phi_u = min(found[0] * phi_inflation, alpha * (1 - ROOM_INSET))
        e_needed = _bisect_smallest(
            lambda e, p=phi_u: _sampled_worst(scenario, p, e, ("U:e",)) < 0.0, e_room
        )
        if e_needed is None:
            break
        e_u = min(e_needed * e_inflation, e_room)
        faces = ultimate_faces(phi_u, e_u) + attraction_shells(phi_u, e_u)
        trial = (faces, {})
        shells_first = sorted(range(len(faces)), key=lambda i: faces[i].name.startswith("U:"))
        if prove(faces, trial[1], shells_first):
            done = tuple(trial[1][i] for i in range(len(faces)))
            return UltimateSet(Verdict.CERTIFIED, phi_u, e_u, e_u, eps_paper, done)
    last: tuple[FaceResult, ...] = ()
    if trial is not None:
        faces, results = trial
        for i in range(len(faces)):  # every face's result, each bound once
            prove(faces, results, [i])
        last = tuple(results[i] for i in range(len(faces)))
    return UltimateSet(
        Verdict.UNKNOWN, None, None, None, eps_paper, last, "candidate boxes could not be proved"
    )
