"""Visibility constraints (8)-(9), the collision constraint h3, and the faces of dK.

K = {h1 = |phi| - alpha <= 0, h2 = rho - L_s cos(alpha)/cos(phi) <= 0, h3 = 2 r_0 - rho <= 0}.
In polar coordinates (rho, theta, phi) K is {|phi| <= alpha, 2 r_0 <= rho <= D / cos(phi)}
with D = L_s cos(alpha), and every face of its boundary is a 2-D box in two of the three
coordinates (the third fixed or a function of the others). theta, the direction of F seen
from L, is free on every face: beta = theta + pi - phi is an affine change of the face
parameter (rho, beta) of the design notes.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from functools import cache
from typing import cast

import sympy as sp
from viscert.models import symbols as s

#: D = L_s cos(alpha): the front edge of the cone of view at phi = 0.
FRONT = s.L_s * sp.cos(s.alpha)


class Constraint(enum.Enum):
    """A constraint of K; the value is the name used in certificates."""

    H1 = "h1"
    H2 = "h2"
    H3 = "h3"
    #: An edge of a convex footprint (viscert.models.footprint); the face name says which.
    EDGE = "edge"
    #: |phi| <= phi_u, a face of the ultimate set (see viscert.models.ultimate).
    BEARING_BOUND = "phi_u"
    #: |rho - r_d| <= e_u, a face of the ultimate set.
    RANGE_BOUND = "e_u"


def cartesian_constraints() -> dict[Constraint, sp.Expr]:
    """(9) and h3 in (x, y, beta), the form the paper differentiates in (13)."""
    rho = sp.sqrt(s.x**2 + s.y**2)
    bearing = s.wrap(sp.atan2(-s.y, -s.x) - s.beta)
    return {
        Constraint.H1: sp.Abs(bearing) - s.alpha,
        Constraint.H2: rho - FRONT / sp.cos(bearing),
        Constraint.H3: 2 * s.r_0 - rho,
    }


def polar_constraints() -> dict[Constraint, sp.Expr]:
    """(9) and h3 in the polar state (rho, theta, phi): :func:`cartesian_constraints` with
    the definitions of :func:`viscert.models.kinematics.polar_of_cartesian` replaced by their
    names."""
    from viscert.models.kinematics import polar_of_cartesian

    rho, _, phi = polar_of_cartesian()
    return {
        c: cast(sp.Expr, h.xreplace({rho: s.rho, phi: s.phi}))
        for c, h in cartesian_constraints().items()
    }


@dataclass(frozen=True)
class Face:
    """A piece of dK on which the constraint ``constraint`` is active.

    ``h`` is the constraint in polar coordinates, smooth on the face (the side faces use
    +phi - alpha or -phi - alpha for |phi| - alpha). ``fixed`` gives the coordinates that the
    face pins down in terms of the free ones; ``free`` lists the free coordinates with their
    (symbolic) bounds. Corners are faces with one free coordinate.
    """

    name: str
    constraint: Constraint
    h: sp.Expr
    fixed: tuple[tuple[sp.Symbol, sp.Expr], ...]
    free: tuple[tuple[sp.Symbol, sp.Expr, sp.Expr], ...]

    def point(self, values: dict[sp.Symbol, sp.Expr]) -> dict[sp.Symbol, sp.Expr]:
        """The full polar state of the face point with free coordinates ``values``."""
        state = dict(values)
        for symbol, expr in self.fixed:
            state[symbol] = cast(sp.Expr, expr.subs(cast(s.SubsMap, values)))
        return state


def _side(sign: int, rho_lo: sp.Expr) -> Face:
    name = "side+" if sign > 0 else "side-"
    return Face(
        name=name,
        constraint=Constraint.H1,
        h=sign * s.phi - s.alpha,
        fixed=((s.phi, sign * s.alpha),),
        free=((s.rho, rho_lo, s.L_s), (s.theta, -sp.pi, sp.pi)),
    )


@cache
def boundary_faces(include_collision: bool = True) -> tuple[Face, ...]:
    """Every face of dK, corners included.

    Without the collision face the side faces reach down to rho = 0, where several laws
    are singular; the certifier must treat that end explicitly.
    """
    rho_lo = 2 * s.r_0 if include_collision else sp.Integer(0)
    h2 = s.rho - FRONT / sp.cos(s.phi)
    faces: list[Face] = [
        _side(+1, rho_lo),
        _side(-1, rho_lo),
        Face(
            name="front",
            constraint=Constraint.H2,
            h=h2,
            fixed=((s.rho, FRONT / sp.cos(s.phi)),),
            free=((s.phi, -s.alpha, s.alpha), (s.theta, -sp.pi, sp.pi)),
        ),
    ]
    if include_collision:
        faces.append(
            Face(
                name="collision",
                constraint=Constraint.H3,
                h=2 * s.r_0 - s.rho,
                fixed=((s.rho, 2 * s.r_0),),
                free=((s.phi, -s.alpha, s.alpha), (s.theta, -sp.pi, sp.pi)),
            )
        )
    # (14): at a corner both active constraints must decrease.
    corners: list[tuple[str, sp.Expr, Constraint, sp.Expr]] = [("front", s.L_s, Constraint.H2, h2)]
    if include_collision:
        corners.append(("collision", 2 * s.r_0, Constraint.H3, 2 * s.r_0 - s.rho))
    for sign in (+1, -1):
        side_h = sign * s.phi - s.alpha
        for other, rho_value, constraint, h in corners:
            label = f"corner{'+' if sign > 0 else '-'}{other}"
            fixed = ((s.phi, sign * s.alpha), (s.rho, rho_value))
            free = ((s.theta, -sp.pi, sp.pi),)
            faces.append(Face(f"{label}:h1", Constraint.H1, side_h, fixed, free))
            faces.append(Face(f"{label}:{constraint.value}", constraint, h, fixed, free))
    return tuple(faces)
