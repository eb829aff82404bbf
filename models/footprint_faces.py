"""The faces of dK for a convex footprint (:mod:`viscert.models.footprint`), in sympy.

One face per edge in the normalised form of :mod:`viscert.models.footprint` (a range face
rho = c / (n . u(phi)) with phi free, or a bearing face phi = phi_e with rho free), two corner
faces per vertex away from F (14), and with the collision arc its face and two corners. The
numbers are the vertices' exact rationals; the bearings and ranges of vertices are exact
sympy expressions (atan, sqrt of rationals), so the numeric bounds are rounded outward like
every other face's (:class:`viscert.models.numeric.FaceModel`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import cache
from typing import cast

import sympy as sp
from viscert.models import symbols as s
from viscert.models.footprint import Footprint
from viscert.models.visibility import Constraint, Face

_THETA = (s.theta, -sp.pi, sp.pi)
#: The parameter along an edge, p = a + t (b - a), t in [0, 1] (the distance form's faces).
EDGE_T = sp.Symbol("t_edge", real=True)
#: The range form is used where every point of the edge is seen within 75 deg of its normal
#: (1 / cos of that angle, the factor between the two forms, at most ~3.9); else the distance.
RANGE_FORM_COS = Fraction(math.cos(math.radians(75.0)))

_Point = tuple[Fraction, Fraction]


def _rational(value: Fraction) -> sp.Rational:
    return cast(sp.Rational, sp.Rational(value.numerator, value.denominator))  # q > 0: finite


def _bearing(x: Fraction, y: Fraction) -> sp.Expr:
    return cast(sp.Expr, sp.atan2(_rational(y), _rational(x)))


def _range(x: Fraction, y: Fraction) -> sp.Expr:
    return cast(sp.Expr, sp.sqrt(_rational(x * x + y * y)))


@dataclass(frozen=True)
class _Edge:
    """Edge ``index`` in the normalised form of the module docstring."""

    index: int
    h: sp.Expr
    #: The fixed coordinates of the edge face and their values (rho(phi), phi_e, or both
    #: as functions of the edge parameter).
    fixed: tuple[tuple[sp.Symbol, sp.Expr], ...]
    #: The free face coordinate with its bounds.
    free: tuple[sp.Symbol, sp.Expr, sp.Expr]

    @property
    def name(self) -> str:
        return f"edge{self.index}"


def _edges(footprint: Footprint, rho_lo: sp.Expr) -> tuple[_Edge, ...]:
    v = footprint.exact
    out = []
    for i, (n, c) in enumerate(footprint.edges()):
        a, b = v[i], v[(i + 1) % len(v)]
        norm2 = n[0] ** 2 + n[1] ** 2
        if c == 0:
            out.append(_bearing_edge(i, n, a, b, rho_lo))
        elif all(c * c >= RANGE_FORM_COS**2 * norm2 * (p[0] ** 2 + p[1] ** 2) for p in (a, b)):
            out.append(_range_edge(i, n, c, a, b))
        else:
            out.append(_distance_edge(i, n, c, a, b))
    return tuple(out)


def _range_edge(i: int, n: tuple[Fraction, Fraction], c: Fraction, a: _Point, b: _Point) -> _Edge:
    """h = sgn(c) (rho - c / (n . u(phi))), the face rho = c / (n . u(phi)) over phi (h2's form)."""
    reach = _rational(c) / (_rational(n[0]) * sp.cos(s.phi) + _rational(n[1]) * sp.sin(s.phi))
    h = sp.sign(c) * (s.rho - reach)
    lo, hi = sorted((_bearing(*a), _bearing(*b)), key=float)
    return _Edge(i, cast(sp.Expr, h), ((s.rho, cast(sp.Expr, reach)),), (s.phi, lo, hi))


def _distance_edge(
    i: int, n: tuple[Fraction, Fraction], c: Fraction, a: _Point, b: _Point
) -> _Edge:
    """h = (n . p - c) / |n| (metres outside the edge's line) on an edge seen from F at a
    grazing angle, where rho - c / (n . u) would divide by n . u ~ 0 (its line passes near F)
    and phi barely moves along it.

    If the foot of the perpendicular from F lies outside the edge, rho is monotone along it
    and parametrises it, p = foot + sigma sqrt(rho^2 - d^2) e (d the distance from F to the
    line, e the unit direction): rho - r_d of the laws is then linear in the face coordinate,
    as on the paper's side faces. Otherwise the edge parameter t of p = a + t (b - a).
    """
    nx, ny, cq = _rational(n[0]), _rational(n[1]), _rational(c)
    h = (s.rho * (nx * sp.cos(s.phi) + ny * sp.sin(s.phi)) - cq) / sp.sqrt(nx**2 + ny**2)
    norm2 = n[0] ** 2 + n[1] ** 2
    foot = (c * n[0] / norm2, c * n[1] / norm2)
    along = (b[0] - a[0], b[1] - a[1])
    side_a = (a[0] - foot[0]) * along[0] + (a[1] - foot[1]) * along[1]
    side_b = (b[0] - foot[0]) * along[0] + (b[1] - foot[1]) * along[1]
    if side_a * side_b > 0:
        sigma = 1 if side_a > 0 else -1
        length = sp.sqrt(_rational(along[0] ** 2 + along[1] ** 2))
        offset = sigma * sp.sqrt(s.rho**2 - _rational(c * c / norm2)) / length
        px = _rational(foot[0]) + offset * _rational(along[0])
        py = _rational(foot[1]) + offset * _rational(along[1])
        lo, hi = sorted((_range(*a), _range(*b)), key=float)
        fixed = ((s.phi, cast(sp.Expr, sp.atan(py / px))),)
        return _Edge(i, cast(sp.Expr, h), fixed, (s.rho, lo, hi))
    px = _rational(a[0]) + EDGE_T * _rational(along[0])
    py = _rational(a[1]) + EDGE_T * _rational(along[1])
    fixed = (
        (s.rho, cast(sp.Expr, sp.sqrt(px**2 + py**2))),
        (s.phi, cast(sp.Expr, sp.atan(py / px))),
    )
    return _Edge(i, cast(sp.Expr, h), fixed, (EDGE_T, sp.Integer(0), sp.Integer(1)))


def _bearing_edge(
    i: int, n: tuple[Fraction, Fraction], a: _Point, b: _Point, rho_lo: sp.Expr
) -> _Edge:
    """h = +-(phi - phi_e) on an edge whose line passes through F (h1's form), rho free."""
    far = b if a == (0, 0) else a
    # d(n . u(phi))/dphi at phi_e > 0: inside (n . u < 0) is phi < phi_e.
    turning = -n[0] * far[1] + n[1] * far[0]
    phi_e = _bearing(*far)
    h = (s.phi - phi_e) if turning > 0 else (phi_e - s.phi)
    if (0, 0) in (a, b):  # an edge from F: down to the collision circle (or F)
        free = (s.rho, rho_lo, _range(*far))
    else:  # F on the edge's line, outside the edge
        lo, hi = sorted((_range(*a), _range(*b)), key=float)
        free = (s.rho, lo, hi)
    return _Edge(i, cast(sp.Expr, h), ((s.phi, phi_e),), free)


@cache
def footprint_faces(footprint: Footprint, mode: str) -> tuple[Face, ...]:
    """Every face of dK for the footprint, corners included (``mode`` of
    :func:`collision_mode`): one per edge, two per vertex away from F (14), and with the
    collision arc ("apex") its face and two corners at the edges through F."""
    if mode not in ("off", "inactive", "apex"):
        raise ValueError(f"mode: got {mode!r}, expected off, inactive or apex")
    rho_lo = 2 * s.r_0 if mode == "apex" else sp.Integer(0)
    edges = _edges(footprint, rho_lo)
    faces = [Face(e.name, Constraint.EDGE, e.h, e.fixed, (e.free, _THETA)) for e in edges]
    h3 = 2 * s.r_0 - s.rho
    apex = footprint.apex
    if mode == "apex":
        assert apex is not None  # collision_mode returns "apex" only with F a vertex
        through = [edges[(apex - 1) % len(edges)], edges[apex]]  # the edges from F
        lo, hi = sorted((e.fixed[0][1] for e in through), key=float)
        faces.append(
            Face("collision", Constraint.H3, h3, ((s.rho, 2 * s.r_0),), ((s.phi, lo, hi), _THETA))
        )
        for e in through:
            fixed = ((s.phi, e.fixed[0][1]), (s.rho, 2 * s.r_0))
            label = f"collision-{e.name}"
            faces.append(Face(f"{label}:{e.name}", Constraint.EDGE, e.h, fixed, (_THETA,)))
            faces.append(Face(f"{label}:h3", Constraint.H3, h3, fixed, (_THETA,)))
    v = footprint.exact
    for j, vertex in enumerate(v):
        if j == apex:
            continue
        fixed = ((s.phi, _bearing(*vertex)), (s.rho, _range(*vertex)))
        for e in (edges[(j - 1) % len(v)], edges[j]):
            faces.append(Face(f"vertex{j}:{e.name}", Constraint.EDGE, e.h, fixed, (_THETA,)))
    return tuple(faces)


def bearing_parametrised_edge(footprint: Footprint, index: int) -> Face:
    """The face of edge ``index`` (its line missing F, c != 0) parametrised by the bearing:
    rho = c / (n . u(phi)), phi between the bearings of its ends, theta free, with the edge's
    own h (range or distance form, :func:`edge_h`).

    The same set of states as the edge face of :func:`footprint_faces` and the same h, so the
    same hdot point by point; only the coordinates differ. A distance edge's own face is
    parametrised by rho or by the edge parameter (square roots and atan in its coordinates);
    in phi every edge with c != 0 has the same shape as a range edge, which the polynomial
    (SOS) form needs. n . u(phi) = c / rho keeps the sign of c on the edge (never 0).
    """
    (nx, ny), c = footprint.edges()[index]
    if c == 0:
        raise ValueError(f"index: got edge {index} through F, expected an edge with c != 0")
    v = footprint.exact
    a, b = v[index], v[(index + 1) % len(v)]
    reach = _rational(c) / (_rational(nx) * sp.cos(s.phi) + _rational(ny) * sp.sin(s.phi))
    lo, hi = sorted((_bearing(*a), _bearing(*b)), key=float)
    h = edge_h(footprint, index)
    return Face(
        f"edge{index}",
        Constraint.EDGE,
        h,
        ((s.rho, cast(sp.Expr, reach)),),
        ((s.phi, lo, hi), _THETA),
    )


def edge_forms(footprint: Footprint) -> tuple[str, ...]:
    """The form of h on every edge: "bearing" (h1's), "range" (h2's) or "distance" (metres
    outside the edge's line); the unit of that edge's margin (rad/s or m/s)."""
    out = []
    for e in _edges(footprint, sp.Integer(0)):
        if e.fixed[0][0] is s.phi and e.free[0] is s.rho and not e.h.has(s.rho):
            out.append("bearing")
        elif e.free[0] is s.phi:
            out.append("range")
        else:
            out.append("distance")
    return tuple(out)


def edge_h(footprint: Footprint, index: int) -> sp.Expr:
    """h of edge ``index`` in the polar coordinates (rho, phi) (the face's constraint)."""
    return _edges(footprint, sp.Integer(0))[index].h


def _outside(footprint: Footprint, index: int, px: sp.Expr, py: sp.Expr) -> sp.Expr:
    """(n . p - c) / |n| of edge ``index``: metres of p outside the edge's line (<= 0 on the
    polygon's side), for p = (px, py), L's position in F's camera frame."""
    (nx, ny), c = footprint.edges()[index]
    scale = sp.sqrt(_rational(nx * nx + ny * ny))
    return cast(sp.Expr, (_rational(nx) * px + _rational(ny) * py - _rational(c)) / scale)


def cartesian_edge(footprint: Footprint, index: int) -> sp.Expr:
    """n . p - c of edge ``index`` with p, L's position in F's frame, in (x, y, beta)."""
    px = -s.x * sp.cos(s.beta) - s.y * sp.sin(s.beta)
    py = s.x * sp.sin(s.beta) - s.y * sp.cos(s.beta)
    return _outside(footprint, index, cast(sp.Expr, px), cast(sp.Expr, py))


def polar_edge(footprint: Footprint, index: int) -> sp.Expr:
    """:func:`cartesian_edge` in the polar state: p = rho (cos phi, sin phi) (module
    docstring of :mod:`viscert.models.footprint`); no division, so interval arithmetic over
    a box of (rho, phi) stays finite wherever the box is."""
    px, py = s.rho * sp.cos(s.phi), s.rho * sp.sin(s.phi)
    return _outside(footprint, index, cast(sp.Expr, px), cast(sp.Expr, py))


def cartesian_edges(footprint: Footprint) -> tuple[sp.Expr, ...]:
    """Every edge's :func:`cartesian_edge`: L is in the polygon iff all are <= 0 (the
    point-in-polygon test of the replays and the start check)."""
    return tuple(cartesian_edge(footprint, i) for i in range(len(footprint.vertices)))


def polar_edges(footprint: Footprint) -> tuple[sp.Expr, ...]:
    """Every edge's :func:`polar_edge` (the polygon test over the mission's follower boxes)."""
    return tuple(polar_edge(footprint, i) for i in range(len(footprint.vertices)))


def polar_box(footprint: Footprint, rho_lo: float) -> Face:
    """The region rho in [rho_lo, largest vertex range], phi in [least, largest vertex
    bearing], theta free: a superset of the footprint's K (the actuator limits are proved on
    it). ``rho_lo`` is taken as an exact rational; the other bounds are exact expressions."""
    v = footprint.exact
    far = [p for p in v if p != (0, 0)]
    hi = max((_range(*p) for p in far), key=float)
    bearings = [_bearing(*p) for p in far]
    lo_phi, hi_phi = min(bearings, key=float), max(bearings, key=float)
    return Face(
        name="K",
        constraint=Constraint.H1,
        h=sp.Integer(0),
        fixed=(),
        free=((s.rho, sp.Rational(Fraction(rho_lo)), hi), _THETA, (s.phi, lo_phi, hi_phi)),
    )
