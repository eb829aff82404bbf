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


def k_region(include_collision: bool = True) -> Face:
    """The region K itself: rho = rho_lo + frac (D / cos(phi) - rho_lo), frac in [0, 1].

    rho_lo = 2 r_0 with the collision face; without it K reaches down to rho = 0 (where the
    ``los`` feed-forward grows without bound: a proof over K then fails honestly there).
    """
    rho_lo = 2 * s.r_0 if include_collision else sp.Integer(0)
    return Face(
        name="K",
        constraint=Constraint.H1,
        h=sp.Integer(0),
        fixed=((s.rho, rho_lo + frac * (FRONT / sp.cos(s.phi) - rho_lo)),),
        free=(
            (frac, sp.Integer(0), sp.Integer(1)),
            (s.theta, -sp.pi, sp.pi),
            (s.phi, -s.alpha, s.alpha),
        ),
    )


#: K with the collision face (rho >= 2 r_0), the region of the default scenario.
K_REGION = k_region(True)


@cache
def input_split(kind: LawKind, which: str, include_collision: bool = True) -> AffineSplit:
    """Affine split of u_F ("u_F") or w_F ("w_F") over the region K, in (frac, theta, phi)
    (derived once per machine, :mod:`viscert.models.derivation_cache`)."""
    if which not in ("u_F", "w_F"):
        raise ValueError(f"which: got {which!r}, expected 'u_F' or 'w_F'")
    key: tuple[str, ...] = ("input_split", kind.value, which)
    if not include_collision:
        key = (*key, "no-collision")
    return cached(key, lambda: _derive_input_split(kind, which, include_collision))


def _derive_input_split(kind: LawKind, which: str, include_collision: bool) -> AffineSplit:
    loop = polar_closed_loop(kind)
    if which == "u_F":
        expr = loop.u_F
    elif which == "w_F":
        expr = loop.w_F
    else:
        raise ValueError(f"which: got {which!r}, expected 'u_F' or 'w_F'")
    expr = expr.subs(s.rho, dict(k_region(include_collision).fixed)[s.rho])
    return affine_split(expr)


def limit_split(
    kind: LawKind, which: str, sign: int, limit: float, include_collision: bool = True
) -> AffineSplit:
    """Split of sign * input - limit: its worst case < 0 on K means sign * input < limit
    (K of :func:`k_region`: with or without the collision face)."""
    base = input_split(kind, which, include_collision)
    value = sp.Float(limit, 17)
    c0, c1, c2, b_u, b_w = (sign * part for part in base.parts())
    return AffineSplit(c0 - value, c1, c2, b_u, b_w)


def measured_region(
    range_noise: float, bearing_noise: float, *, include_collision: bool = True
) -> Face:
    """A box of *measured* states (rho_m, theta, phi_m) holding K inflated by the noise box.

    A noisy follower evaluates the law at rho_m = rho + e_rho, phi_m = phi + e_phi with
    (rho, phi) in K, |e_rho| <= E_R, |e_phi| <= E_PHI. Over K, 2 r_0 <= rho <= L_s (the range
    bound L_s cos(alpha) / cos(phi) is largest at |phi| = alpha) and |phi| <= alpha, so the
    box rho_m in [2 r_0 - E_R, L_s + E_R], |phi_m| <= alpha + E_PHI (theta free) holds every
    measured state (without the collision face K reaches down to rho = 0: then
    rho_m >= -E_R). The noise bounds enter as exact rationals of the given floats.
    """
    e_r, e_phi = sp.Rational(range_noise), sp.Rational(bearing_noise)
    rho_lo = 2 * s.r_0 - e_r if include_collision else -e_r
    return Face(
        name="K + noise",
        constraint=Constraint.H1,
        h=sp.Integer(0),
        fixed=(),
        free=(
            (s.rho, rho_lo, s.L_s + e_r),
            (s.theta, -sp.pi, sp.pi),
            (s.phi, -s.alpha - e_phi, s.alpha + e_phi),
        ),
    )


@cache
def measured_input_split(kind: LawKind, which: str) -> AffineSplit:
    """Affine split of u_F or w_F of the law at a measured state, in (rho, theta, phi).

    The law (12) in polar form with the measured values in place of rho and phi (what
    :func:`viscert.models.sampled.measured_command` substitutes), not re-parametrised.
    """
    loop = polar_closed_loop(kind)
    if which == "u_F":
        return affine_split(loop.u_F)
    if which == "w_F":
        return affine_split(loop.w_F)
    raise ValueError(f"which: got {which!r}, expected 'u_F' or 'w_F'")


def measured_limit_split(kind: LawKind, which: str, sign: int, limit: float) -> AffineSplit:
    """Split of sign * input - limit at a measured state (see :func:`measured_region`)."""
    base = measured_input_split(kind, which)
    value = sp.Float(limit, 17)
    c0, c1, c2, b_u, b_w = (sign * part for part in base.parts())
    return AffineSplit(c0 - value, c1, c2, b_u, b_w)


def region_and_split(
    kind: LawKind,
    which: str,
    sign: int,
    limit: float,
    footprint: Footprint | None,
    rho_lo: float,
    include_collision: bool = True,
) -> tuple[Face, AffineSplit]:
    """The region over which a limit is proved and the split of ``sign * input - limit`` there.

    The paper's K (:func:`k_region`, down to rho = 0 without ``include_collision``) without
    a footprint; with one, the polar box
    [rho_lo, max range] x [min bearing, max bearing] of the footprint, a superset of its K (a
    limit proved there holds on K; conservative, never unsound). ``rho_lo`` is 2 r_0 when
    the collision face is on, else the footprint's minimum range (0 when F is a vertex).
    """
    if footprint is None:
        region = k_region(include_collision)
        return region, limit_split(kind, which, sign, limit, include_collision)
    from viscert.models.footprint_faces import polar_box

    region = polar_box(footprint, rho_lo)
    expr = polar_closed_loop(kind).u_F if which == "u_F" else polar_closed_loop(kind).w_F
    base = affine_split(expr)
    value = sp.Float(limit, 17)
    c0, c1, c2, b_u, b_w = (sign * part for part in base.parts())
    return region, AffineSplit(c0 - value, c1, c2, b_u, b_w)
