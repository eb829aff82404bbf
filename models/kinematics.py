"""Unicycle kinematics (1) and the relative kinematics (5)-(7), derived rather than typed in.

The relative position r = R(-theta_L) (r_F - r_L) of F in the leader frame is differentiated
with sympy from (1)-(4); :func:`relative_dynamics` returns the result, which a test compares
with the printed (7).
"""

from __future__ import annotations

from typing import cast

import sympy as sp
from viscert.models import symbols as s

t = sp.Symbol("t", real=True)


def unicycle(theta: sp.Expr, u: sp.Expr, w: sp.Expr) -> sp.Matrix:
    """(1): d/dt (x_i, y_i, theta_i) = (u cos(theta), u sin(theta), w)."""
    return sp.Matrix([u * sp.cos(theta), u * sp.sin(theta), w])


def rotation_minus(theta_L: sp.Expr) -> sp.Matrix:
    """(3): R(-theta_L), which maps global vectors into the leader frame."""
    return sp.Matrix([[sp.cos(theta_L), sp.sin(theta_L)], [-sp.sin(theta_L), sp.cos(theta_L)]])


def derive_relative_dynamics() -> sp.Matrix:
    """Differentiate r = R(-theta_L)(r_F - r_L) and beta = theta_F - theta_L along (1).

    Returns d/dt (x, y, beta) in terms of the leader-frame state (x, y, beta) and both
    robots' inputs; the global positions and theta_L are eliminated.
    """
    xL, yL, thL, xF, yF, thF = (sp.Function(n)(t) for n in ("xL", "yL", "thL", "xF", "yF", "thF"))
    leader = unicycle(thL, s.u_L, s.w_L)
    follower = unicycle(thF, s.u_F, s.w_F)
    rates = {
        sp.Derivative(xL, t): leader[0],
        sp.Derivative(yL, t): leader[1],
        sp.Derivative(thL, t): leader[2],
        sp.Derivative(xF, t): follower[0],
        sp.Derivative(yF, t): follower[1],
        sp.Derivative(thF, t): follower[2],
    }
    r = rotation_minus(thL) * sp.Matrix([xF - xL, yF - yL])  # (2)
    r_dot = r.diff(t).subs(rates)
    beta_dot = (thF - thL).diff(t).subs(cast(s.SubsMap, rates))  # (6)
    # Eliminate the global quantities: theta_F = beta + theta_L, r_F - r_L = R(theta_L) r.
    dx, dy = sp.symbols("dx dy", real=True)
    to_local = {xF: xL + dx, yF: yL + dy, thF: s.beta + thL}
    rel = sp.Matrix([r_dot[0], r_dot[1], beta_dot]).subs(to_local)
    back = rotation_minus(thL).T * sp.Matrix([s.x, s.y])  # (dx, dy) in terms of (x, y)
    rel = rel.subs({dx: back[0], dy: back[1]})
    return sp.simplify(sp.expand_trig(rel))


def relative_dynamics(v_F: tuple[sp.Expr, sp.Expr] = (s.u_F, s.w_F)) -> sp.Matrix:
    """(7): qdot = f(q) v_F + g(q) v_L for q = (x, y, beta), with F's inputs substituted."""
    u_F, w_F = v_F
    return sp.Matrix(
        [
            u_F * sp.cos(s.beta) - s.u_L + s.y * s.w_L,
            u_F * sp.sin(s.beta) - s.x * s.w_L,
            w_F - s.w_L,
        ]
    )


def polar_rates(qdot: sp.Matrix) -> sp.Matrix:
    """(rho, theta, phi) rates from Cartesian rates, before substituting the polar state.

    rho = |r|, theta = atan2(y, x), phi = atan2(-y, -x) - beta: the gradients of these are
    rational in (x, y), so no branch of atan2 enters the rates.
    """
    r2 = s.x**2 + s.y**2
    rho_dot = (s.x * qdot[0] + s.y * qdot[1]) / sp.sqrt(r2)
    theta_dot = (s.x * qdot[1] - s.y * qdot[0]) / r2
    phi_dot = theta_dot - qdot[2]
    return sp.Matrix([rho_dot, theta_dot, phi_dot])


def follower_offset_global(theta_L: sp.Expr) -> sp.Matrix:
    """F's position relative to L in the global frame, from the polar state: the inverse of
    (2), R(theta_L) (x, y) with (x, y) = rho (cos, sin)(theta); simplified to
    rho (cos, sin)(theta_L + theta), the form with tight interval enclosures."""
    offset = rotation_minus(theta_L).T * sp.Matrix([s.x, s.y])
    return sp.Matrix([sp.trigsimp(sp.expand_trig(e.subs(cartesian_in_polar()))) for e in offset])


def polar_of_cartesian() -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """(rho, theta, phi) of the Cartesian state (x, y, beta): the definitions behind
    :func:`polar_rates` (theta: direction of F from L; phi: bearing of L in F's frame)."""
    return (
        sp.sqrt(s.x**2 + s.y**2),
        sp.atan2(s.y, s.x),
        cast(sp.Expr, s.wrap(sp.atan2(-s.y, -s.x) - s.beta)),
    )


def cartesian_in_polar() -> dict[sp.Symbol, sp.Expr]:
    """The substitution (x, y, beta) -> polar state; beta = theta + pi - phi."""
    return {
        s.x: s.rho * sp.cos(s.theta),
        s.y: s.rho * sp.sin(s.theta),
        s.beta: s.theta + sp.pi - s.phi,
    }
