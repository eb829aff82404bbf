"""The faces of dK for a convex footprint (:mod:`viscert.models.footprint`), in sympy.

One face per edge in the normalised form of :mod:`viscert.models.footprint` (a range face
rho = c / (n . u(phi)) with phi free, or a bearing face phi = phi_e with rho free), two corner
faces per vertex away from F (14), and with the collision arc its face and two corners. The
numbers are the vertices' exact rationals; the bearings and ranges of vertices are exact
sympy expressions (atan, sqrt of rationals), so the numeric bounds are rounded outward like
every other face's (:class:`viscert.models.numeric.FaceModel`).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import cache
from typing import cast

import sympy as sp
from viscert.models import symbols as s
from viscert.models.footprint import Footprint
from viscert.models.visibility import Constraint, Face

_THETA = (s.theta, -sp.pi, sp.pi)


def _rational(value: Fraction) -> sp.Rational:
    return sp.Rational(value.numerator, value.denominator)


def _bearing(x: Fraction, y: Fraction) -> sp.Expr:
    return cast(sp.Expr, sp.atan2(_rational(y), _rational(x)))


def _range(x: Fraction, y: Fraction) -> sp.Expr:
    return cast(sp.Expr, sp.sqrt(_rational(x * x + y * y)))


@dataclass(frozen=True)
class _Edge:
    """Edge ``index`` in the normalised form of the module docstring."""

    index: int
    h: sp.Expr
    #: The fixed coordinate of the edge face and its value (rho(phi), or phi_e).
    fixed: tuple[sp.Symbol, sp.Expr]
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
        if c != 0:
            reach = _rational(c) / (
                _rational(n[0]) * sp.cos(s.phi) + _rational(n[1]) * sp.sin(s.phi)
            )
            h = sp.sign(c) * (s.rho - reach)
            lo, hi = sorted((_bearing(*a), _bearing(*b)), key=float)
            out.append(_Edge(i, cast(sp.Expr, h), (s.rho, cast(sp.Expr, reach)), (s.phi, lo, hi)))
            continue
        far = b if a == (0, 0) else a
        # d(n . u(phi))/dphi at phi_e > 0: inside (n . u < 0) is phi < phi_e.
        turning = -n[0] * far[1] + n[1] * far[0]
        phi_e = _bearing(*far)
        h = (s.phi - phi_e) if turning > 0 else (phi_e - s.phi)
        out.append(_Edge(i, cast(sp.Expr, h), (s.phi, phi_e), (s.rho, rho_lo, _range(*far))))
    return tuple(out)


@cache
def footprint_faces(footprint: Footprint, mode: str) -> tuple[Face, ...]:
    """Every face of dK for the footprint, corners included (``mode`` of
    :func:`collision_mode`): one per edge, two per vertex away from F (14), and with the
    collision arc ("apex") its face and two corners at the edges through F."""
    if mode not in ("off", "inactive", "apex"):
        raise ValueError(f"mode: got {mode!r}, expected off, inactive or apex")
    rho_lo = 2 * s.r_0 if mode == "apex" else sp.Integer(0)
    edges = _edges(footprint, rho_lo)
    faces = [Face(e.name, Constraint.EDGE, e.h, (e.fixed,), (e.free, _THETA)) for e in edges]
    h3 = 2 * s.r_0 - s.rho
    apex = footprint.apex
    if mode == "apex":
        assert apex is not None  # collision_mode returns "apex" only with F a vertex
        through = [e for e in edges if e.fixed[0] is s.phi]
        lo, hi = sorted((e.fixed[1] for e in through), key=float)
        faces.append(
            Face("collision", Constraint.H3, h3, ((s.rho, 2 * s.r_0),), ((s.phi, lo, hi), _THETA))
        )
        for e in through:
            fixed = ((s.phi, e.fixed[1]), (s.rho, 2 * s.r_0))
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


def edge_h(footprint: Footprint, index: int) -> sp.Expr:
    """h of edge ``index`` in the polar coordinates (rho, phi) (the face's constraint)."""
    return _edges(footprint, sp.Integer(0))[index].h


def cartesian_edge(footprint: Footprint, index: int) -> sp.Expr:
    """n . p - c of edge ``index`` with p, L's position in F's frame, in (x, y, beta)."""
    (nx, ny), c = footprint.edges()[index]
    scale = sp.sqrt(_rational(nx * nx + ny * ny))  # metres outside the edge's line
    px = -s.x * sp.cos(s.beta) - s.y * sp.sin(s.beta)
    py = s.x * sp.sin(s.beta) - s.y * sp.cos(s.beta)
    return cast(sp.Expr, (_rational(nx) * px + _rational(ny) * py - _rational(c)) / scale)
