"""Lie derivatives (13) of the constraints along the closed loop, split into affine parts.

On every face, hdot_k = c0(q) + k1 c1(q) + k2 c2(q) + b_u(q) u_L + b_w(q) w_L. The split is
exact (tests prove the second derivatives in k1, k2, u_L, w_L vanish identically), so the
worst case over the leader box is a closed form and each face point cuts a half-plane out
of gain space.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cache
from typing import cast

import sympy as sp
from viscert.models import symbols as s
from viscert.models.closed_loop import cartesian_closed_loop, polar_closed_loop
from viscert.models.derivation_cache import cached
from viscert.models.parameters import LawKind
from viscert.models.visibility import Constraint, Face, cartesian_constraints

#: Face coordinates that enter the parts polynomially and are worth collecting terms by.
LINEAR_COORDINATES = ("frac", "rho")


@dataclass(frozen=True)
class AffineSplit:
    """hdot = c0 + k1 c1 + k2 c2 + b_u u_L + b_w w_L, each part free of k1, k2, u_L, w_L."""

    c0: sp.Expr
    c1: sp.Expr
    c2: sp.Expr
    b_u: sp.Expr
    b_w: sp.Expr

    def parts(self) -> tuple[sp.Expr, ...]:
        return (self.c0, self.c1, self.c2, self.b_u, self.b_w)

    def recombine(self) -> sp.Expr:
        return self.c0 + s.k1 * self.c1 + s.k2 * self.c2 + s.u_L * self.b_u + s.w_L * self.b_w


def polar_hdot(kind: LawKind, h: sp.Expr) -> sp.Expr:
    """(13) in polar coordinates: dh/drho rho_dot + dh/dphi phi_dot (h does not see theta)."""
    rates = polar_closed_loop(kind).rates
    return (
        sp.diff(h, s.rho) * rates[0] + sp.diff(h, s.theta) * rates[1] + sp.diff(h, s.phi) * rates[2]
    )


def affine_split(hdot: sp.Expr) -> AffineSplit:
    """Split hdot into its parts; the caller's tests check that the split is exact."""
    zero = {s.k1: 0, s.k2: 0, s.u_L: 0, s.w_L: 0}
    return AffineSplit(
        c0=hdot.subs(zero),
        c1=sp.diff(hdot, s.k1).subs(zero),
        c2=sp.diff(hdot, s.k2).subs(zero),
        b_u=sp.diff(hdot, s.u_L).subs(zero),
        b_w=sp.diff(hdot, s.w_L).subs(zero),
    )


@cache
def polar_split(kind: LawKind, h: sp.Expr) -> AffineSplit:
    """The affine parts of hdot for the polar constraint ``h``, before fixing a face."""
    return affine_split(polar_hdot(kind, h))


@cache
def face_split(kind: LawKind, face: Face) -> AffineSplit:
    """The affine parts of hdot on ``face``, in the face's free coordinates.

    Derived once per machine (seconds of trigsimp), then read from
    :mod:`viscert.models.derivation_cache`.
    """
    return cached(("face_split", kind.value, repr(face)), lambda: _derive_face_split(kind, face))


def _derive_face_split(kind: LawKind, face: Face) -> AffineSplit:
    fixed = dict(face.fixed)

    def on_face(part: sp.Expr) -> sp.Expr:
        # Substitute rho before phi: the front face pins rho as a function of phi.
        part = cast(sp.Expr, part.subs(s.rho, fixed[s.rho])) if s.rho in fixed else part
        part = cast(sp.Expr, part.subs(s.phi, fixed[s.phi])) if s.phi in fixed else part
        if kind is not LawKind.FIXED:
            # Small enough to simplify, which cancels terms like r_d cos(phi) - (r_d + e)
            # cos(phi) that interval arithmetic would otherwise widen (dependency problem).
            part = cast(sp.Expr, sp.trigsimp(sp.expand(part)))
            # Group by the face's range-like coordinates: frac (D - r cos(phi)) keeps its sign
            # in interval arithmetic, frac D - frac r cos(phi) does not (dependency problem).
            linear = [v for v, _, _ in face.free if v.name in LINEAR_COORDINATES]
            if linear:
                part = sp.collect(part, linear)
                # Inside sign() too: a sign whose argument keeps its sign over a box makes
                # the box smooth, and only smooth boxes get the tight mean-value form.
                part = cast(
                    sp.Expr,
                    part.replace(
                        lambda e: isinstance(e, sp.sign),
                        lambda e: sp.sign(sp.collect(sp.expand(e.args[0]), linear)),
                    ),
                )
        return part

    return AffineSplit(*(on_face(part) for part in polar_split(kind, face.h).parts()))


@cache
def cartesian_hdot(kind: LawKind, constraint: Constraint) -> sp.Expr:
    """(13) as the paper writes it: grad h_k (x, y, beta) . qdot of the closed loop."""
    h = cartesian_constraints()[constraint]
    qdot = cartesian_closed_loop(kind).rates
    grad = [sp.diff(h, v) for v in s.CARTESIAN_STATE]
    return sum(
        (g * r for g, r in zip(grad, cast(Iterable[sp.Expr], qdot), strict=True)), sp.Integer(0)
    )


@cache
def jacobian_form(kind: LawKind) -> sp.Matrix:
    """(14): J_h(q) qdot for h = (h1, h2), both rows negative at a corner."""
    return sp.Matrix([cartesian_hdot(kind, c) for c in (Constraint.H1, Constraint.H2)])
