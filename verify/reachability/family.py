"""Shrunken copies of K, each proved invariant under the ORIGINAL closed loop.

A member M(alpha', D', R', rho_lo) of the family is the set

    {|phi| <= alpha',  rho_lo <= rho,  rho <= D' / cos(phi),  rho <= R'}

(polar state; theta free). With alpha' <= alpha, D' <= D = L_s cos(alpha), R' <= L_s and
rho_lo >= 2 r_0 it is a subset of K. If every face of M satisfies hdot_k < 0 for every
admissible leader input (Nagumo, as for K itself), M is invariant, hence inside the
invariance kernel of K; a union of such members is invariant too.

Why the faces can be reused: the generated closed loop (7) + (12) depends on r_d, k1, k2,
u_LM, w_LM and gamma only, never on alpha, L_s or r_0 (tests/test_reach_family.py checks
the free symbols). So the side, collision and front faces of a *modified* scenario (alpha',
L_s', r_0') are faces of M under the original closed loop. The range cap rho = R' is new:
it is bounded as the 3-D region rho in [R', R'] of one symbolic template, so its split is
generated once per law.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from viscert.invariance.branch_and_bound import bound_face
from viscert.invariance.certificate import FaceResult, Verdict
from viscert.models import symbols as s
from viscert.models.errors import ParameterError
from viscert.models.lie import AffineSplit, face_split
from viscert.models.numeric import FaceModel, face_models, split_model
from viscert.models.parameters import Formation, LawKind, Scenario, Sensor
from viscert.models.visibility import Constraint, Face

#: Box budget per face of a member (the members are searched many times: keep it small).
MEMBER_MAX_BOXES = 20_000
#: A member whose cap is within this relative distance of the front edge has no cap.
CAP_RTOL = 1e-12
#: Overlap [rad] of the front piece and the cap at their junction phi = acos(D' / R'): the
#: float junction may be off by ulps, and checking a little more of either face is sound.
JUNCTION_OVERLAP = 1e-9
#: The faces of the modified scenario's K that are faces of the member.
SIDE_FACES = ("side+", "side-", "collision")

_rho_hi = sp.Symbol("rho_hi", positive=True)
_phi_lo, _phi_hi = sp.symbols("phi_lo phi_hi", real=True)
#: The range cap rho = R' as a region (rho, phi, theta); only its h and free names matter.
CAP_TEMPLATE = Face(
    name="cap",
    constraint=Constraint.H2,
    h=s.rho,
    fixed=(),
    free=((s.rho, _rho_hi, _rho_hi), (s.phi, _phi_lo, _phi_hi), (s.theta, -sp.pi, sp.pi)),
)


#: The chamfer rho cos(phi -+ c) = E as a face (phi, theta): c and E ride on the scenario's
#: alpha and L_s, which the closed loop does not see (the family's reuse argument), so one
#: split per law serves every chamfer; the face is evaluated with alpha := c, L_s := E.
CHAMFER_TEMPLATES = {
    sign: Face(
        name="chamfer+" if sign > 0 else "chamfer-",
        constraint=Constraint.H2,
        h=s.rho * sp.cos(s.phi - sign * s.alpha) - s.L_s,
        fixed=((s.rho, s.L_s / sp.cos(s.phi - sign * s.alpha)),),
        free=((s.phi, _phi_lo, _phi_hi), (s.theta, -sp.pi, sp.pi)),
    )
    for sign in (+1, -1)
}


#: One chamfer segment: rho cos(|phi| - c) <= E on from_phi <= |phi| <= to_phi.
Segment = tuple[float, float, float, float]


@dataclass(frozen=True)
class Member:
    """M = {|phi| <= alpha, rho_lo <= rho <= min(R, D / cos(phi))} (polar, theta free),
    cut near the corners by a convex polyline of chamfer segments (c, E, from, to):
    rho cos(|phi| - c) <= E for |phi| in [from, to] (the front's corners are where the
    under-tuned formations leave K: issue 12)."""

    alpha: float
    front: float
    cap: float
    rho_lo: float
    chamfer: tuple[Segment, ...] = ()

    def chamfer_angle(self) -> float:
        """|phi| beyond which the chamfer is the outer face (alpha if there is none)."""
        return self.chamfer[0][2] if self.chamfer else self.alpha

    def rho_max(self, phi_abs: float) -> float:
        """The outer range at |phi| = phi_abs."""
        top = min(self.cap, self.front / math.cos(phi_abs))
        for c, E, lo, hi in self.chamfer:
            if lo <= phi_abs <= hi:
                top = min(top, E / math.cos(phi_abs - c))
        return top

    @property
    def cap_angle(self) -> float:
        """|phi| beyond which the cap rho = R is the outer face (alpha if there is no cap)."""
        if self.cap >= self.front / math.cos(self.alpha) * (1 - CAP_RTOL):
            return self.alpha
        if self.cap <= self.front:
            return 0.0
        return math.acos(self.front / self.cap)

    def to_json(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def full_member(scenario: Scenario) -> Member:
    """K itself as a member (rho_lo = 2 r_0, or 0 without the collision face)."""
    sensor = scenario.sensor
    rho_lo = 2 * scenario.formation.r_0 if scenario.include_collision else 0.0
    return Member(sensor.alpha, sensor.front_distance, sensor.L_s, rho_lo)


def check_member(scenario: Scenario, member: Member) -> None:
    """ParameterError unless ``member`` is a subset of K with the positive range it needs."""
    whole = full_member(scenario)
    rho_lo_min = max(whole.rho_lo, 0.0)
    checks = (
        ("alpha", 0.0 < member.alpha <= whole.alpha, f"in (0, {whole.alpha:g}]"),
        (
            "front",
            scenario.formation.r_d < member.front <= whole.front,
            f"in (r_d, {whole.front:g}]",
        ),
        ("cap", scenario.formation.r_d < member.cap <= whole.cap, f"in (r_d, {whole.cap:g}]"),
        (
            "rho_lo",
            rho_lo_min <= member.rho_lo <= scenario.formation.r_d and member.rho_lo > 0,
            f"in [{rho_lo_min:g}, r_d] and > 0",
        ),
    )
    for name, ok, expected in checks:
        if not ok:
            raise ParameterError(f"member.{name}", getattr(member, name), expected)


def _modified(scenario: Scenario, alpha: float, L_s: float, rho_lo: float) -> Scenario:
    """``scenario`` with another sensor and r_0: the same closed loop, other faces."""
    formation = Formation(r_0=rho_lo / 2, r_d=scenario.formation.r_d, sensor=Sensor(alpha, L_s))
    return dataclasses.replace(scenario, formation=formation, include_collision=True)


@cache
def cap_split(kind: LawKind) -> AffineSplit:
    """hdot of h = rho (the cap's rho - R') in (rho, phi, theta): generated once per law."""
    return face_split(kind, CAP_TEMPLATE)


def _cap_face(member: Member, sign: int) -> Face:
    """The cap piece rho = R', sign phi in [cap_angle, alpha] (exact 53-bit bounds)."""
    rho = sp.Float(member.cap, 17)
    inner = sp.Float(max(member.cap_angle - JUNCTION_OVERLAP, 0.0), 17)
    outer = sp.Float(member.alpha, 17)
    phi = (s.phi, inner, outer) if sign > 0 else (s.phi, -outer, -inner)
    return dataclasses.replace(
        CAP_TEMPLATE,
        name="cap+" if sign > 0 else "cap-",
        free=((s.rho, rho, rho), phi, (s.theta, -sp.pi, sp.pi)),
    )


def chamfer_member(
    scenario: Scenario,
    alpha: float,
    angles: Sequence[float] | NDArray[np.float64],
    depths: Sequence[float] | NDArray[np.float64],
    rho_lo: float,
) -> Member:
    """The full-front member of half angle ``alpha`` cut by the polyline through the points
    at |phi| = angles[j], depths[j] [m] inside the front line (angles increasing to alpha,
    depths[0] = 0 on the front)."""
    D = scenario.sensor.front_distance
    points = [(D - g, (D - g) * math.tan(a)) for a, g in zip(angles, depths, strict=True)]
    segments = []
    for j in range(len(points) - 1):
        (u0, v0), (u1, v1) = points[j], points[j + 1]
        c = math.atan2(u0 - u1, v1 - v0)  # the outward normal (dv, -du) at angle c
        E = u0 * math.cos(c) + v0 * math.sin(c)
        segments.append((c, E, float(angles[j]), float(angles[j + 1])))
    return Member(alpha, D, D / math.cos(alpha), rho_lo, tuple(segments))


def _chamfer_faces(scenario: Scenario, member: Member) -> list[tuple[FaceModel, Scenario]]:
    """The front piece |phi| <= chamfer_angle, then every chamfer segment on both sides,
    evaluated with alpha := c, L_s := E (see CHAMFER_TEMPLATES)."""
    kind = scenario.law.kind
    angle = member.chamfer_angle()
    reach = min(angle + JUNCTION_OVERLAP, member.alpha)
    front = _modified(scenario, reach, member.front / math.cos(reach), member.rho_lo)
    out = [(m, front) for m in face_models(kind, True) if m.face.name == "front"]
    for c, E, lo, hi in member.chamfer:
        tilt = _modified(scenario, c, E, member.rho_lo)
        inner = sp.Float(max(lo - JUNCTION_OVERLAP, 0.0), 17)
        outer = sp.Float(min(hi + JUNCTION_OVERLAP, member.alpha), 17)
        for sign, template in CHAMFER_TEMPLATES.items():
            phi = (s.phi, inner, outer) if sign > 0 else (s.phi, -outer, -inner)
            face = dataclasses.replace(template, free=(phi, (s.theta, -sp.pi, sp.pi)))
            out.append((split_model(face, chamfer_split(kind, sign)), tilt))
    return out


@cache
def chamfer_split(kind: LawKind, sign: int) -> AffineSplit:
    """hdot of the chamfer rho cos(phi -+ alpha) - L_s: generated once per law and side."""
    return face_split(kind, CHAMFER_TEMPLATES[sign])


def member_faces(scenario: Scenario, member: Member) -> list[tuple[FaceModel, Scenario]]:
    """(face model, scenario to evaluate it with) for every face of ``member``."""
    check_member(scenario, member)
    if member.chamfer:
        side_top = member.rho_max(member.alpha)
        sides = _modified(scenario, member.alpha, side_top, member.rho_lo)
        out = [
            (m, sides) for m in face_models(scenario.law.kind, True) if m.face.name in SIDE_FACES
        ]
        return out + _chamfer_faces(scenario, member)
    kind = scenario.law.kind
    angle = member.cap_angle
    side_top = min(member.cap, member.front / math.cos(member.alpha))
    sides = _modified(scenario, member.alpha, side_top, member.rho_lo)
    out: list[tuple[FaceModel, Scenario]] = [
        (m, sides) for m in face_models(kind, True) if m.face.name in SIDE_FACES
    ]
    if angle > 0.0:
        # The front piece |phi| <= angle: the front face of K(alpha = angle, L_s = D'/cos).
        reach = min(angle + JUNCTION_OVERLAP, member.alpha) if angle < member.alpha else angle
        front = _modified(scenario, reach, member.front / math.cos(reach), member.rho_lo)
        out += [(m, front) for m in face_models(kind, True) if m.face.name == "front"]
    if angle < member.alpha:
        for sign in (+1, -1):
            out.append((split_model(_cap_face(member, sign), cap_split(kind)), scenario))
    return out


@dataclass(frozen=True)
class MemberResult:
    """A member and its verdict: CERTIFIED only when every face is."""

    member: Member
    verdict: Verdict
    margin: float
    faces: tuple[FaceResult, ...]


def certify_member(
    scenario: Scenario, member: Member, *, max_boxes: int = MEMBER_MAX_BOXES
) -> MemberResult:
    """Prove hdot < 0 on every face of ``member`` (sound: interval B&B + arb re-check).

    Stops at the first face that is not certified (a member is all or nothing).
    """
    results = []
    for model, evaluated_with in member_faces(scenario, member):
        result = bound_face(model, evaluated_with, max_boxes=max_boxes, margin_tol=math.inf)
        results.append(result)
        if result.verdict is not Verdict.CERTIFIED:
            return MemberResult(member, result.verdict, result.margin, tuple(results))
    margin = max(r.margin for r in results)
    return MemberResult(member, Verdict.CERTIFIED, margin, tuple(results))
