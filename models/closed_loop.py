"""The closed loop (7) + (12) in Cartesian form (for simulation) and in polar form (for faces).

Both forms come from the same :class:`viscert.models.laws.LawGeometry`. The polar form uses the
chain rule through rho = |r|, theta = atan2(y, x), phi = atan2(-y, -x) - beta, so for the
line-of-sight laws varphi = theta + pi and its rate is *literally* theta_dot: the
cancellation behind phidot = -k2 phi + w_L happens symbolically, not numerically.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import cast

import sympy as sp
from viscert.models import symbols as s
from viscert.models.derivation_cache import cached
from viscert.models.kinematics import cartesian_in_polar, polar_rates, relative_dynamics
from viscert.models.laws import LawGeometry, heading_error, law_geometry, psi, speed_law
from viscert.models.parameters import LawKind


@dataclass(frozen=True)
class ClosedLoop:
    """Follower inputs and state rates of one law, with v_L = (u_L, w_L) symbolic."""

    kind: LawKind
    u_F: sp.Expr
    w_F: sp.Expr
    #: d/dt of the state: (x, y, beta) for Cartesian, (rho, theta, phi) for polar.
    rates: sp.Matrix


def _tidy(arg: sp.Expr) -> sp.Expr:
    return cast(sp.Expr, sp.factor(sp.trigsimp(sp.expand_trig(arg))))


def _sign_of(arg: sp.Expr) -> sp.Expr:
    """sign(arg) with the factors known positive on K dropped.

    cos(phi) > 0 because |phi| <= alpha < pi/2 on K; a sign whose argument keeps such a
    factor would give a needlessly loose enclosure where the factor's range is wide.
    """
    factors = sp.Mul.make_args(_tidy(arg))
    kept = [f for f in factors if f != sp.cos(s.phi) and not f.is_positive]
    return sp.sign(sp.Mul(*kept))


def _simplify_signs(expr: sp.Expr) -> sp.Expr:
    """Simplify the arguments of sign() and square roots: tight enclosures need them plain."""
    expr = cast(
        sp.Expr,
        expr.replace(
            lambda e: isinstance(e, sp.Pow) and e.exp == sp.Rational(1, 2),
            lambda e: sp.sqrt(_tidy(e.base)),
        ),
    )
    expr = cast(
        sp.Expr, expr.replace(lambda e: isinstance(e, sp.sign), lambda e: _sign_of(e.args[0]))
    )
    return cast(sp.Expr, expr.replace(lambda e: isinstance(e, sp.Mul), _merge_abs_sign))


def _merge_abs_sign(term: sp.Mul) -> sp.Expr:
    """|a| sign(a) -> a and |a| sign(-a) -> -a: exact, and tight where a changes sign."""
    factors = list(term.args)
    for i, absolute in enumerate(factors):
        if not isinstance(absolute, sp.Abs):
            continue
        inner = absolute.args[0]
        for j, sgn in enumerate(factors):
            if isinstance(sgn, sp.sign) and sgn.args[0] in (inner, -inner):
                value = inner if sgn.args[0] == inner else -inner
                rest = [f for k, f in enumerate(factors) if k not in (i, j)]
                return sp.Mul(value, *rest)
    return term


def _polar(expr: sp.Expr) -> sp.Expr:
    return cast(
        sp.Expr, expr.subs(psi, s.theta + sp.pi).subs(cast(s.SubsMap, cartesian_in_polar()))
    )


@cache
def open_loop_polar_rates() -> sp.Matrix:
    """(rho, theta, phi) rates of (7) with u_F, w_F, u_L, w_L symbolic."""
    rates = polar_rates(relative_dynamics()).subs(cartesian_in_polar())
    return sp.Matrix([sp.simplify(sp.expand_trig(r)) for r in rates])


@cache
def cartesian_closed_loop(kind: LawKind) -> ClosedLoop:
    """(7) with (12) substituted, in (x, y, beta); varphidot along the closed loop (derived
    once per machine, :mod:`viscert.models.derivation_cache`)."""
    return cached(("cartesian_closed_loop", kind.value), lambda: _derive_cartesian(kind))


def _derive_cartesian(kind: LawKind) -> ClosedLoop:
    geometry = law_geometry(kind)
    varphi = geometry.varphi.subs(psi, sp.atan2(-s.y, -s.x))
    u_F = speed_law(geometry)
    open_loop = relative_dynamics((u_F, s.w_F))
    varphi_dot = sp.diff(varphi, s.x) * open_loop[0] + sp.diff(varphi, s.y) * open_loop[1]
    err = s.wrap(s.beta - varphi)
    w_F = -s.k2 * err + (varphi_dot if geometry.feed_forward else 0)
    return ClosedLoop(kind, u_F, w_F, relative_dynamics((u_F, w_F)))


def _polar_heading_error(geometry: LawGeometry) -> sp.Expr:
    """wrap(beta - varphi) in polar form.

    For the line-of-sight laws beta - varphi = -phi exactly, and wrap is the identity
    because the state space of interest has |phi| <= alpha < pi/2.
    """
    if geometry.kind in (LawKind.LOS, LawKind.LOS_MEASURED):
        return -s.phi
    return _polar(heading_error(geometry))


@cache
def polar_closed_loop(kind: LawKind) -> ClosedLoop:
    """(rho, theta, phi) rates of the closed loop, valid where |phi| < pi/2 and rho > 0.

    Derived once per machine (seconds of trigsimp), then read from
    :mod:`viscert.models.derivation_cache`.
    """
    return cached(("polar_closed_loop", kind.value), lambda: _derive_polar(kind))


def _derive_polar(kind: LawKind) -> ClosedLoop:
    geometry = law_geometry(kind)
    raw = open_loop_polar_rates()
    u_F = _simplify_signs(_polar(speed_law(geometry)))
    rho_dot = cast(sp.Expr, raw[0]).subs(s.u_F, u_F)
    theta_dot = cast(sp.Expr, raw[1]).subs(s.u_F, u_F)
    varphi = _polar(geometry.varphi)
    varphi_dot = sp.diff(varphi, s.rho) * rho_dot + sp.diff(varphi, s.theta) * theta_dot
    w_F = -s.k2 * _polar_heading_error(geometry) + (varphi_dot if geometry.feed_forward else 0)
    rates = raw.subs({s.u_F: u_F, s.w_F: w_F})
    if geometry.kind is not LawKind.FIXED:
        # Small enough to expand, which cancels the feed-forward terms exactly.
        rates = sp.Matrix([sp.expand(r) for r in rates])
    return ClosedLoop(kind, u_F, w_F, rates)
