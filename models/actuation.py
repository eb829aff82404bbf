"""Follower actuator demands over K: u_F and w_F split into affine parts in the gains.

u_F (12a) and w_F (12b) are affine in (k1, k2) and in v_L, like hdot, so the actuator limits
|u_F| <= u_FM and |w_F| <= w_FM over K are checked with the same machinery: each sign of
each input is an "actuator region" whose split is +-(input) - limit, and the limit holds on
K exactly when the worst case over the leader box is < 0 on the whole region.
"""

from __future__ import annotations

from functools import cache

import sympy as sp
from viscert.models import symbols as s
from viscert.models.closed_loop import polar_closed_loop
from viscert.models.derivation_cache import cached
from viscert.models.footprint import Footprint
from viscert.models.lie import AffineSplit, affine_split
from viscert.models.parameters import LawKind
from viscert.models.ultimate import frac
from viscert.models.visibility import FRONT, Constraint, Face

#: The region K itself: rho = 2 r_0 + frac (D / cos(phi) - 2 r_0), frac in [0, 1].
K_REGION = Face(
    name="K",
    constraint=Constraint.H1,
    h=sp.Integer(0),
    fixed=((s.rho, 2 * s.r_0 + frac * (FRONT / sp.cos(s.phi) - 2 * s.r_0)),),
    free=(
        (frac, sp.Integer(0), sp.Integer(1)),
        (s.theta, -sp.pi, sp.pi),
        (s.phi, -s.alpha, s.alpha),
    ),
)


@cache
def input_split(kind: LawKind, which: str) -> AffineSplit:
    """Affine split of u_F ("u_F") or w_F ("w_F") over the region K, in (frac, theta, phi)
    (derived once per machine, :mod:`viscert.models.derivation_cache`)."""
    if which not in ("u_F", "w_F"):
        raise ValueError(f"which: got {which!r}, expected 'u_F' or 'w_F'")
    return cached(("input_split", kind.value, which), lambda: _derive_input_split(kind, which))


def _derive_input_split(kind: LawKind, which: str) -> AffineSplit:
    loop = polar_closed_loop(kind)
    if which == "u_F":
        expr = loop.u_F
    elif which == "w_F":
        expr = loop.w_F
    else:
        raise ValueError(f"which: got {which!r}, expected 'u_F' or 'w_F'")
    expr = expr.subs(s.rho, dict(K_REGION.fixed)[s.rho])
    return affine_split(expr)


def limit_split(kind: LawKind, which: str, sign: int, limit: float) -> AffineSplit:
    """Split of sign * input - limit: its worst case < 0 on K means sign * input < limit."""
    base = input_split(kind, which)
    value = sp.Float(limit, 17)
    c0, c1, c2, b_u, b_w = (sign * part for part in base.parts())
    return AffineSplit(c0 - value, c1, c2, b_u, b_w)


def region_and_split(
    kind: LawKind, which: str, sign: int, limit: float, footprint: Footprint | None, rho_lo: float
) -> tuple[Face, AffineSplit]:
    """The region over which a limit is proved and the split of ``sign * input - limit`` there.

    The paper's K (:data:`K_REGION`) without a footprint; with one, the polar box
    [rho_lo, max range] x [min bearing, max bearing] of the footprint, a superset of its K (a
    limit proved there holds on K; conservative, never unsound). ``rho_lo`` is 2 r_0 when
    the collision face is on, else the footprint's minimum range (0 when F is a vertex).
    """
    if footprint is None:
        return K_REGION, limit_split(kind, which, sign, limit)
    from viscert.models.footprint_faces import polar_box

    region = polar_box(footprint, rho_lo)
    expr = polar_closed_loop(kind).u_F if which == "u_F" else polar_closed_loop(kind).w_F
    base = affine_split(expr)
    value = sp.Float(limit, 17)
    c0, c1, c2, b_u, b_w = (sign * part for part in base.parts())
    return region, AffineSplit(c0 - value, c1, c2, b_u, b_w)
