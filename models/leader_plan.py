"""The leader's plan in a corridor map (Section IV): the per-cell law (17) and the corner turn.

In the k-th cell of the sequence L tracks the dipolar field (10) centred at the midpoint m_k
of the exit face with p = n_k, the exit normal (pointing into the next cell):

    F(r1) = 3 (p . r1) r1 - p |r1|^2,  r1 = (X_L, Y_L) - m_k,  varphi_Lk = atan2(F_y, F_x),
    u_L = const,  w_L = -k_L wrap(theta_L - varphi_Lk) + varphidot_Lk                    (17)

with varphidot along L's own motion, d/dt (X_L, Y_L) = u_L (cos theta_L, sin theta_L). In
exit-face coordinates (a along p, b along the face; the cell is a <= 0) F = (2a^2 - b^2, 3ab):
on the exit face F = (-b^2, 0) points back into the cell except at the midpoint, on the sides
b = b_hi > 0 (b_lo < 0) F . n_in = -3 a b_hi > 0, and on the back face a = -d F . n_in =
2 d^2 - b^2 > 0 iff d > |b| / sqrt 2 -- the depth check of :mod:`viscert.models.cellmap`.

Corner manoeuvre (Fig. 5): when L reaches the exit face of cell k (EXIT_CAPTURE before it,
where the field is still regular) and the next cell's exit normal differs from n_k, L first
re-orients to the tangent lambda_1 of CL -- C beside a follower straight behind L, i.e. its
heading turned by asin(r_d / R_L) towards the turn, as in :mod:`viscert.models.turning` -- by a
point
turn (u_L = 0, |w_L| = w_LM; a deviation from u_L = const that the paper's re-orientation
implies), then turns with w_Lc = sign(w_L) u_L / R_L, w_L the rate (17) of the next cell's
field at that instant, until E, where its heading equals the next exit normal; then it
tracks the next field. The hybrid simulation of these phases is in
:mod:`viscert.mission.simulation`.

Every numeric function is generated with sympy from :func:`viscert.models.dipolar.dipolar_field` and
:func:`viscert.models.laws.leader_law`; nothing is retyped.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import cast

import numpy as np
import sympy as sp
from viscert.models import symbols as s
from viscert.models.cellmap import CellMap, Face
from viscert.models.codegen import FloatArray, to_numpy
from viscert.models.dipolar import dipolar_field
from viscert.models.errors import ParameterError
from viscert.models.laws import leader_law

#: L hands over to the next cell's law this far [m] before the exit face: the field (10)
#: vanishes at its centre, through which every integral curve passes, so varphi_L and
#: varphidot_L (hence w_L) are unbounded there (the curvature of the curves grows like
#: |a|^(-1/2) near the centre).
EXIT_CAPTURE = 0.02
#: Exit normals closer than this (1 - cos of the angle between them) count as parallel.
PARALLEL_TOL = 1e-9

# Global-frame leader pose, field centre and direction of p, and the law's constants.
X, Y, theta_L = sp.symbols("X Y theta_L", real=True)
c_x, c_y, psi_p = sp.symbols("c_x c_y psi_p", real=True)
u_const, k_L = sp.symbols("u_const k_L", positive=True)
FIELD_ARGS: tuple[sp.Symbol, ...] = (X, Y, c_x, c_y, psi_p)
LAW_ARGS: tuple[sp.Symbol, ...] = (X, Y, theta_L, c_x, c_y, psi_p, u_const, k_L)


@cache
def leader_field_exprs() -> tuple[sp.Matrix, sp.Expr, sp.Expr]:
    """(F, varphi_L, w_L) of (10) and (17b) in the global frame, symbolic."""
    r1 = sp.Matrix([X - c_x, Y - c_y])
    p = sp.Matrix([sp.cos(psi_p), sp.sin(psi_p)])
    field = dipolar_field(r1, p)
    varphi = sp.atan2(field[1], field[0])
    # varphidot along L's motion (1): the gradient of varphi times u_L (cos, sin)(theta_L).
    varphi_dot = u_const * (
        sp.diff(varphi, X) * sp.cos(theta_L) + sp.diff(varphi, Y) * sp.sin(theta_L)
    )
    _, w_L = leader_law(theta_L, varphi, varphi_dot, k_L, u_const)
    return field, varphi, w_L


# Exit-face coordinates of L (a along p, b along the face, from the field centre) and its
# heading error e = theta_L - varphi_L.
a_face, b_face, e_head = sp.symbols("a_face b_face e_head", real=True)
FACE_STATE: tuple[sp.Symbol, ...] = (a_face, b_face, e_head)
FACE_ARGS: tuple[sp.Symbol, ...] = (*FACE_STATE, u_const, k_L)


@cache
def face_frame_law() -> tuple[sp.Matrix, sp.Expr]:
    """((a, b, e) rates, w_L) of L under (17) in exit-face coordinates, symbolic.

    The field centre at the origin, p = +a; L's heading theta_L = varphi_L + e. By (17b)
    e' = w_L - varphidot_L = -k_L e: the law cancels varphidot by construction (a test checks
    the identity numerically), so the heading error decays exactly as e0 exp(-k_L t). Valid
    for |e| < pi (wrap is the identity) and (a, b) != 0 (the field's centre).
    """
    _, varphi, w_L = leader_field_exprs()
    sub = {c_x: 0, c_y: 0, psi_p: 0, X: a_face, Y: b_face}
    theta = varphi.subs(sub) + e_head
    w = w_L.subs(sub).subs(theta_L, theta)
    w = w.replace(lambda x: isinstance(x, s.wrap), lambda x: x.args[0])

    def tidy(expr: sp.Expr) -> sp.Expr:  # factored coefficients: tight interval enclosures
        trig = [sp.sin(e_head), sp.cos(e_head)]
        return sp.collect(sp.expand(sp.expand_trig(expr)), trig, sp.factor)

    rates = sp.Matrix([tidy(u_const * sp.cos(theta)), tidy(u_const * sp.sin(theta)), -k_L * e_head])
    w = tidy(w)
    return rates, w


# Approach coordinates: L at (a, b) = -rho_L (cos psi_L, sin psi_L) from the field centre
# (psi_L = 0: straight behind the exit midpoint, on the axis).
rho_L = sp.Symbol("rho_L", positive=True)
psi_L = sp.Symbol("psi_L", real=True)
APPROACH_STATE: tuple[sp.Symbol, ...] = (rho_L, psi_L, e_head)
APPROACH_ARGS: tuple[sp.Symbol, ...] = (*APPROACH_STATE, u_const, k_L)


def approach_to_face() -> dict[sp.Symbol, sp.Expr]:
    """The substitution (a, b) -> approach coordinates."""
    return {a_face: -rho_L * sp.cos(psi_L), b_face: -rho_L * sp.sin(psi_L)}


@cache
def approach_frame_law() -> tuple[sp.Matrix, sp.Expr]:
    """((rho_L, psi_L, e) rates, w_L) of :func:`face_frame_law` in approach coordinates.

    The field (10) is homogeneous, so rho_L' and rho_L psi_L' depend on (psi_L, e) only:
    the form that keeps interval enclosures tight as L nears the centre, where the
    Cartesian form's terms of order 1/|r1| cancel.
    """
    rates, w = face_frame_law()
    sub = approach_to_face()
    a, b = sub[a_face], sub[b_face]
    rate_a, rate_b, subs = cast(sp.Expr, rates[0]), cast(sp.Expr, rates[1]), cast(s.SubsMap, sub)
    da, db = rate_a.subs(subs), rate_b.subs(subs)
    rho_dot = sp.trigsimp(sp.factor((a * da + b * db) / rho_L))
    psi_dot = sp.trigsimp(sp.factor((a * db - b * da) / rho_L**2))
    turn = sp.trigsimp(sp.factor((w + k_L * e_head).subs(sub)))  # (17b) without -k_L e
    return sp.Matrix([rho_dot, psi_dot, -k_L * e_head]), -k_L * e_head + turn


# A corner arc: start pose (x0, y0, theta0), signed radius sR = u_L / w_L (w_L constant).
arc_x0, arc_y0, arc_theta0, arc_theta, arc_radius = sp.symbols(
    "arc_x0 arc_y0 arc_theta0 arc_theta arc_radius", real=True
)
ARC_ARGS: tuple[sp.Symbol, ...] = (arc_x0, arc_y0, arc_theta0, arc_theta, arc_radius)


@cache
def arc_position() -> sp.Matrix:
    """L's position on a corner arc once its heading is ``arc_theta``, symbolic.

    (1) with w_L = u_L / sR constant: dP/dtheta = (dP/dt) / w_L = sR (cos, sin)(theta),
    integrated from theta0: P0 + sR (sin theta - sin theta0, cos theta0 - cos theta).
    """
    from viscert.models.kinematics import unicycle

    tau = sp.Symbol("tau", real=True)
    velocity = unicycle(tau, u_const, u_const / arc_radius)
    rate = cast(sp.Expr, velocity[2])
    return sp.Matrix(
        [
            start + sp.integrate(sp.simplify(v / rate), (tau, arc_theta0, arc_theta))
            for start, v in ((arc_x0, velocity[0]), (arc_y0, velocity[1]))
        ]
    )


def _scalar_wrap(a: float) -> float:
    return math.pi - math.fmod(math.fmod(math.pi - a, 2 * math.pi) + 2 * math.pi, 2 * math.pi)


@cache
def field_function() -> Callable[..., tuple[FloatArray, ...]]:
    """(F_x, F_y) of the leader field as f(X, Y, c_x, c_y, psi_p), vectorised."""
    field, _, _ = leader_field_exprs()
    return to_numpy(list(cast(Iterable[sp.Expr], field)), FIELD_ARGS)


@cache
def turn_rate_function() -> Callable[..., tuple[FloatArray, ...]]:
    """(varphi_L, w_L) of (17) as f(X, Y, theta_L, c_x, c_y, psi_p, u_L, k_L), vectorised."""
    _, varphi, w_L = leader_field_exprs()
    return to_numpy([varphi, w_L], LAW_ARGS)


@cache
def scalar_turn_rate() -> Callable[..., float]:
    """w_L of (17) on Python floats (math module): the fast form for the integrator."""
    _, _, w_L = leader_field_exprs()
    return sp.lambdify(LAW_ARGS, w_L, modules=[{"wrap": _scalar_wrap}, "math"], cse=True)


@dataclass(frozen=True)
class Leg:
    """The k-th cell of the sequence: its exit face, and how L enters the next cell."""

    index: int
    cell_name: str
    exit_face: Face
    #: Direction of p (the exit normal) [rad].
    direction: float
    #: R_L of the corner turn into the next cell, None for a straight transition or the end.
    turn_radius: float | None

    @property
    def centre(self) -> tuple[float, float]:
        return self.exit_face.midpoint

    def field(self, x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The dipolar field (10) of this cell at global points."""
        fx, fy = field_function()(x, y, *self.centre, self.direction)
        return fx, fy

    def turn_rate(self, x: float, y: float, theta: float, u_L: float, k: float) -> float:
        """w_L of (17) for this cell's field."""
        return float(scalar_turn_rate()(x, y, theta, *self.centre, self.direction, u_L, k))


@dataclass(frozen=True)
class LeaderPlan:
    """The legs of a map's sequence with the leader's constants u_L (17a) and k_L (17b)."""

    legs: tuple[Leg, ...]
    u_L: float
    k_L: float
    goal_stop: float

    @property
    def goal(self) -> tuple[float, float]:
        return self.legs[-1].centre


def is_corner(a: Face, b: Face) -> bool:
    """Whether leaving through ``a`` and then ``b`` needs a turn (normals not parallel)."""
    return 1.0 - (a.normal[0] * b.normal[0] + a.normal[1] * b.normal[1]) > PARALLEL_TOL


def leader_plan(cellmap: CellMap, R_L: float | Mapping[int, float]) -> LeaderPlan:
    """The plan of ``cellmap`` with turning radius R_L [m] at each corner.

    ``R_L`` is one radius for every corner or a mapping from k (the corner between the k-th
    and (k+1)-th cells of the sequence) to its radius; every corner needs one, > 0. The safe
    interval (19) is not enforced here: a mission with a bad R_L is meant to fail visibly.
    """
    faces = [cellmap.exit_face(k) for k in range(len(cellmap.sequence))]
    legs = []
    for k, face in enumerate(faces):
        radius = None
        if k + 1 < len(faces) and is_corner(face, faces[k + 1]):
            radius = R_L.get(k) if isinstance(R_L, Mapping) else R_L
            name = f"R_L[{k}]" if isinstance(R_L, Mapping) else "R_L"
            if radius is None or isinstance(radius, bool) or not isinstance(radius, int | float):
                raise ParameterError(name, radius, f"a turning radius [m] for corner {k}")
            if not (math.isfinite(radius) and radius > 0.0):
                raise ParameterError(name, radius, "a finite radius > 0 m")
            radius = float(radius)
        legs.append(
            Leg(
                k,
                cellmap.plan_cells[k].name,
                face,
                math.atan2(face.normal[1], face.normal[0]),
                radius,
            )
        )
    return LeaderPlan(tuple(legs), cellmap.u_L, cellmap.k_L, cellmap.goal_stop)


def corner_turn_rate(w_L_next: float, u_L: float, R_L: float) -> float:
    """w_Lc = sign(w_L) u_L / R_L (Section IV), w_L the rate (17) of the next cell's field."""
    return math.copysign(u_L / R_L, w_L_next)


def integral_curve(
    leg: Leg, start: tuple[float, float], *, length: float, steps: int = 4000
) -> FloatArray:
    """Points of the field's integral curve from ``start``, by unit-speed RK4 (arc length).

    The curve is traced along F/|F|, so it stops only at the centre (where F = 0).
    """

    def unit(p: FloatArray) -> FloatArray:
        fx, fy = leg.field(p[0], p[1])
        v = np.array([float(fx), float(fy)])
        n = float(np.hypot(*v))
        return v / n if n > 0.0 else np.zeros(2)

    h = length / steps
    path = [np.asarray(start, dtype=float)]
    for _ in range(steps):
        p = path[-1]
        k1 = unit(p)
        k2 = unit(p + 0.5 * h * k1)
        k3 = unit(p + 0.5 * h * k2)
        k4 = unit(p + h * k3)
        path.append(p + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))
    return np.array(path)
