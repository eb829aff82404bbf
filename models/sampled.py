"""Symbolic forms behind the sampled-data certificate: the plant with the command free.

A sampled follower does not apply the law at the current state: it holds a command computed
from an old, noisy measurement. So the certificate needs the plant (7) with (u_F, w_F) as free
inputs, and the law as a function of *measured* range, bearing (and, for the feed-forward of
``los``, the direction theta and leader input at the sample), apart. Both are derived here
from the same kinematics and law geometry as the continuous-time closed loop
(:mod:`viscert.models.closed_loop`), never typed in.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import cast

import sympy as sp
from viscert.models import symbols as s
from viscert.models.closed_loop import open_loop_polar_rates, polar_closed_loop
from viscert.models.parameters import LawKind
from viscert.models.visibility import Face

#: Measured range, bearing, and the theta and leader input of the sample (los feed-forward).
rho_m, phi_m, theta_m, u_Lm, w_Lm = sp.symbols("rho_m phi_m theta_m u_Lm w_Lm", real=True)
MEASURED: tuple[sp.Symbol, ...] = (rho_m, phi_m, theta_m, u_Lm, w_Lm)
#: The follower's command, free.
COMMAND: tuple[sp.Symbol, ...] = (s.u_F, s.w_F)


@dataclass(frozen=True)
class CommandSplit:
    """hdot on a face = a_u u_F + a_w w_F + b_u u_L + b_w w_L (+ c, zero for h1, h2, h3)."""

    c: sp.Expr
    a_u: sp.Expr
    a_w: sp.Expr
    b_u: sp.Expr
    b_w: sp.Expr

    def parts(self) -> tuple[sp.Expr, ...]:
        return (self.c, self.a_u, self.a_w, self.b_u, self.b_w)

    def recombine(self) -> sp.Expr:
        return self.c + self.a_u * s.u_F + self.a_w * s.w_F + self.b_u * s.u_L + self.b_w * s.w_L


def _on_face(expr: sp.Expr, face: Face) -> sp.Expr:
    fixed = dict(face.fixed)
    # rho before phi: the front face pins rho as a function of phi.
    expr = cast(sp.Expr, expr.subs(s.rho, fixed[s.rho])) if s.rho in fixed else expr
    expr = cast(sp.Expr, expr.subs(s.phi, fixed[s.phi])) if s.phi in fixed else expr
    return cast(sp.Expr, sp.expand(expr))


@cache
def command_split(face: Face) -> CommandSplit:
    """(13) on ``face`` along the open loop (7): hdot affine in (u_F, w_F, u_L, w_L).

    h depends on (rho, phi) only, so hdot = dh/drho rho_dot + dh/dphi phi_dot with the
    polar rates of (7); the parts are collected by the four inputs (exact: a test recombines).
    """
    rates = open_loop_polar_rates()
    hdot = sp.expand(sp.diff(face.h, s.rho) * rates[0] + sp.diff(face.h, s.phi) * rates[2])
    zero = {s.u_F: 0, s.w_F: 0, s.u_L: 0, s.w_L: 0}
    parts = [
        hdot.subs(zero),
        *(sp.diff(hdot, v).subs(zero) for v in (s.u_F, s.w_F, s.u_L, s.w_L)),
    ]
    return CommandSplit(*(_on_face(cast(sp.Expr, p), face) for p in parts))


@cache
def face_state(face: Face) -> tuple[sp.Expr, sp.Expr]:
    """(rho, phi) of a point of ``face`` in its free coordinates."""
    fixed = dict(face.fixed)
    rho = fixed.get(s.rho, s.rho)
    phi = fixed.get(s.phi, s.phi)
    return cast(sp.Expr, sp.sympify(rho).subs(s.phi, phi)), cast(sp.Expr, sp.sympify(phi))


@cache
def measured_command(kind: LawKind) -> tuple[sp.Expr, sp.Expr]:
    """(u_F, w_F) of the law (12) at a measured state: rho -> rho_m, phi -> phi_m, ...

    For ``los-measured`` only rho_m and phi_m enter; for ``los`` the feed-forward also takes
    theta and (u_L, w_L) at the sample, which the idealised follower is assumed to know.
    """
    loop = polar_closed_loop(kind)
    subs = {s.rho: rho_m, s.phi: phi_m, s.theta: theta_m, s.u_L: u_Lm, s.w_L: w_Lm}
    return (
        cast(sp.Expr, sp.expand(loop.u_F.subs(subs))),
        cast(sp.Expr, sp.expand(loop.w_F.subs(subs))),
    )


@cache
def state_rates() -> tuple[sp.Expr, sp.Expr]:
    """(rho_dot, phi_dot) of (7) with the command free, expanded (1/rho terms apart).

    Expanded so that rho w_F / rho cancels symbolically: interval arithmetic would widen it.
    """
    rates = open_loop_polar_rates()
    return cast(sp.Expr, sp.expand(rates[0])), cast(sp.Expr, sp.expand(rates[2]))
