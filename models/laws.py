"""Follower laws (12) for the three desired-position choices, and the leader law (17).

Each law is given by its desired position r_d_vec, the unit vector p and the reference
direction varphi, all in Cartesian leader-frame coordinates; :func:`follower_inputs`
turns them into (u_F, w_F) with varphidot taken along the closed-loop motion.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import sympy as sp
from viscert.models import symbols as s
from viscert.models.dipolar import dipolar_field
from viscert.models.parameters import LawKind

#: Stands for atan2(-y, -x), the direction from F towards L, before the polar substitution.
psi = sp.Symbol("psi", real=True)


@dataclass(frozen=True)
class LawGeometry:
    """Desired position, dipole direction and reference heading of a law (Cartesian)."""

    kind: LawKind
    r_d_vec: sp.Matrix
    p: sp.Matrix
    #: varphi in terms of x, y and the symbol ``psi`` = atan2(-y, -x).
    varphi: sp.Expr
    feed_forward: bool


def law_geometry(kind: LawKind) -> LawGeometry:
    """The desired position of each law (Section III-B).

    Line of sight: r_d_vec = r_d r/|r| on the segment L-F, p = -r/|r|; then
    F(r1) = -2 e^2 r/|r| (e = |r| - r_d) points along p, so varphi = atan2(-y, -x) with
    the removable singularity at e = 0 filled in. Fixed: r_d_vec = -r_d (cos g, sin g),
    p = (cos g, sin g), varphi = atan2(F_y, F_x), undefined at the centre r1 = 0.
    """
    r = sp.Matrix([s.x, s.y])
    norm = sp.sqrt(s.x**2 + s.y**2)
    if kind in (LawKind.LOS, LawKind.LOS_MEASURED):
        return LawGeometry(
            kind=kind,
            r_d_vec=cast(sp.Matrix, s.r_d * r / norm),
            p=-r / norm,
            varphi=psi,
            feed_forward=kind is LawKind.LOS,
        )
    if kind is LawKind.FIXED:
        p = sp.Matrix([sp.cos(s.gamma), sp.sin(s.gamma)])
        r_d_vec = cast(sp.Matrix, -s.r_d * p)
        field = dipolar_field(r - r_d_vec, p)
        return LawGeometry(
            kind=kind,
            r_d_vec=r_d_vec,
            p=p,
            varphi=sp.atan2(field[1], field[0]),
            feed_forward=True,
        )
    raise ValueError(f"law: got {kind!r}, expected a LawKind")


def speed_law(geometry: LawGeometry) -> sp.Expr:
    """(12a): u_F = -k1 sgn(r1 . (cos b, sin b)) |r1| - sgn(p . r1) u_LM."""
    r1 = sp.Matrix([s.x, s.y]) - geometry.r_d_vec
    heading = sp.Matrix([sp.cos(s.beta), sp.sin(s.beta)])
    return (
        -s.k1 * sp.sign(r1.dot(heading)) * sp.sqrt(r1.dot(r1))
        - sp.sign(geometry.p.dot(r1)) * s.u_LM
    )


def heading_error(geometry: LawGeometry) -> sp.Expr:
    """wrap(beta - varphi), the error regulated by (12b)."""
    return cast(sp.Expr, s.wrap(s.beta - geometry.varphi))


def leader_law(
    theta_L: sp.Expr, varphi_L: sp.Expr, varphi_L_dot: sp.Expr, k_L: sp.Expr, u_const: sp.Expr
) -> tuple[sp.Expr, sp.Expr]:
    """(17): u_L = const <= u_LM, w_L = -k_L wrap(theta_L - varphi_L) + varphi_L_dot."""
    return u_const, -k_L * s.wrap(theta_L - varphi_L) + varphi_L_dot
