"""Numeric forms of the model for one law, generated once and cached.

A :class:`FaceModel` (:mod:`viscert.models.numeric_forms`, the sympy-free half) carries, for
one face of dK, the affine parts (c0, c1, c2, b_u, b_w) of hdot as a numpy callable and a
CasADi Function of (free face coordinates..., scenario constants...); the CasADi form is built
on first use, so that CasADi is not imported by a certifier run that never needs it. This module
generates the forms from the sympy model (:func:`face_forms`). :func:`closed_loop_rhs` is the
Cartesian closed loop (7) + (12) for simulations.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from functools import cache
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import sympy as sp
from viscert.models import symbols as s
from viscert.models.closed_loop import cartesian_closed_loop
from viscert.models.codegen import FloatArray, generated_function, to_casadi, to_numpy
from viscert.models.footprint import Footprint
from viscert.models.lie import AffineSplit, face_split
from viscert.models.numeric_forms import (
    BOUND_ULPS,
    FaceForms,
    FaceModel,
    face_models,
    model_of,
    polar_to_cartesian,
    scenario_face_models,
    scenario_vector,
)
from viscert.models.parameters import LawKind, Scenario
from viscert.models.visibility import Constraint, Face, cartesian_constraints

if TYPE_CHECKING:  # CasADi is built on first use of FaceModel.casadi_parts (only tests use it)
    import casadi as ca

__all__ = [  # the re-exports of numeric_forms and this module's own names
    "BOUND_ULPS",
    "FaceModel",
    "cartesian_to_polar",
    "casadi_parts",
    "closed_loop_rhs",
    "constraint_values",
    "face_forms",
    "face_model",
    "face_models",
    "face_point",
    "follower_inputs",
    "footprint_face_models",
    "forms_of",
    "leader_frame",
    "polar_to_cartesian",
    "scenario_face_models",
    "scenario_subs",
    "scenario_vector",
    "split_model",
]


def forms_of(face: Face, split: AffineSplit) -> FaceForms:
    """The numeric forms (generated sources, exact bounds) of ``split`` over ``face``."""
    args = tuple(v for v, _, _ in face.free) + s.SCENARIO
    flat = [bound for _, lo, hi in face.free for bound in (lo, hi)]
    return FaceForms(
        name=face.name,
        constraint=face.constraint.value,
        free_names=tuple(v.name for v, _, _ in face.free),
        parts=generated_function(split.parts(), args),
        bounds=generated_function(flat, s.SCENARIO),
        exact_bounds=tuple(_exact(bound) for bound in flat),
    )


def face_forms(kind: LawKind, face: Face) -> FaceForms:
    """The numeric forms of hdot's affine split on ``face`` under ``kind``."""
    return forms_of(face, face_split(kind, face))


def _exact(bound: sp.Expr) -> float | None:
    """The float value of ``bound`` if it is a rational number that float64 holds exactly."""
    if not bound.is_Rational:
        return None
    value = float(bound)
    return value if sp.Rational(value) == bound else None


def face_point(
    face: Face, free: tuple[sp.Symbol, ...], free_values: FloatArray, scenario: Scenario
) -> dict[str, float]:
    """The polar state (rho, theta, phi) of a face point (:meth:`FaceModel.point`)."""
    values = scenario_subs(scenario)
    values.update(dict(zip(free, (float(v) for v in free_values), strict=True)))
    state = face.point({v: cast(sp.Expr, values[v]) for v in free})
    subs = cast(Any, values)  # sympy's stubs do not take a dict of floats
    return {str(k): float(sp.sympify(state[k]).subs(subs)) for k in s.POLAR_STATE}


def _casadi_name(label: str) -> str:
    """A valid CasADi function name (letters, digits, single underscores) for ``label``."""
    spelled = label.replace("+", "p").replace("-", "m").replace("|", "abs").replace("<=", "le")
    name = re.sub(r"[^A-Za-z0-9]+", "_", spelled).strip("_")
    return name if name[:1].isalpha() else "f_" + name


def scenario_subs(scenario: Scenario) -> dict[sp.Symbol, float]:
    """sympy substitution of every scenario symbol."""
    named = scenario.symbol_values()
    return {sym: named[str(sym)] for sym in s.SCENARIO}


@cache
def face_model(kind: LawKind, face: Face) -> FaceModel:
    """Generated numeric forms of the affine split of hdot on ``face``."""
    return model_of(face_forms(kind, face), lambda: (face, face_split(kind, face)))


@cache
def split_model(face: Face, split: AffineSplit) -> FaceModel:
    """Numeric forms of an arbitrary affine split over the region ``face`` parametrises."""
    return model_of(forms_of(face, split), lambda: (face, split))


@cache
def casadi_parts(face: Face, split: AffineSplit, args: tuple[sp.Symbol, ...]) -> ca.Function:
    """The CasADi Function of a split (see :attr:`FaceModel.casadi_parts`)."""
    return to_casadi(_casadi_name(face.name), split.parts(), args)


@cache
def footprint_face_models(kind: LawKind, footprint: Footprint, mode: str) -> tuple[FaceModel, ...]:
    """Generated numeric forms of every face of a footprint's dK (``mode``: see
    :func:`viscert.models.footprint.collision_mode`)."""
    from viscert.models.footprint_faces import footprint_faces

    return tuple(face_model(kind, face) for face in footprint_faces(footprint, mode))


@cache
def closed_loop_rhs(kind: LawKind) -> Callable[..., tuple[FloatArray, ...]]:
    """(xdot, ydot, betadot) of the closed loop as f(x, y, beta, u_L, w_L, *scenario)."""
    loop = cartesian_closed_loop(kind)
    rates = cast(list[sp.Expr], list(cast(Any, loop.rates)))  # a sympy Matrix iterates
    return to_numpy(rates, (*s.CARTESIAN_STATE, *s.LEADER_INPUT, *s.SCENARIO))


@cache
def follower_inputs(kind: LawKind) -> Callable[..., tuple[FloatArray, ...]]:
    """(u_F, w_F) of the law as f(x, y, beta, u_L, w_L, *scenario)."""
    loop = cartesian_closed_loop(kind)
    return to_numpy([loop.u_F, loop.w_F], (*s.CARTESIAN_STATE, *s.LEADER_INPUT, *s.SCENARIO))


@cache
def constraint_values() -> Callable[..., tuple[FloatArray, ...]]:
    """(h1, h2, h3) in Cartesian coordinates as f(x, y, beta, *scenario)."""
    h = cartesian_constraints()
    return to_numpy(
        [h[c] for c in (Constraint.H1, Constraint.H2, Constraint.H3)],
        (*s.CARTESIAN_STATE, *s.SCENARIO),
    )


@cache
def footprint_edge_values(footprint: Footprint) -> Callable[..., tuple[FloatArray, ...]]:
    """Every edge's metres outside its line
    (:func:`viscert.models.footprint_faces.cartesian_edges`) as f(x, y, beta, *scenario)."""
    from viscert.models.footprint_faces import cartesian_edges

    return to_numpy(list(cartesian_edges(footprint)), (*s.CARTESIAN_STATE, *s.SCENARIO))


def view_values(
    scenario: Scenario, x: Any, y: Any, beta: Any
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray | None]:
    """(h1, h2, h3, edges) of F's states (x, y, beta) against the scenario's K.

    The paper's triangle: (9) and h3, ``edges`` None. A footprint: ``edges`` holds every
    edge's metres outside its line (one column per edge), h1 = h2 = their maximum (<= 0 iff
    L is in the polygon, metres, not the paper's h1/h2) and h3 = 2 r_0 - rho (kept whatever
    the collision mode: the robots must not touch). The one place the replays and the start
    check ask "is L in view", so no caller can test the triangle for a footprint.
    """
    consts = scenario_vector(scenario)
    h1, h2, h3 = (np.asarray(v, dtype=np.float64) for v in constraint_values()(x, y, beta, *consts))
    if scenario.footprint is None:
        return h1, h2, h3, None
    shape = np.broadcast(np.asarray(x), np.asarray(y), np.asarray(beta)).shape
    columns = [
        np.broadcast_to(np.asarray(v, dtype=np.float64), shape)
        for v in footprint_edge_values(scenario.footprint)(x, y, beta, *consts)
    ]
    edges = np.stack(columns, axis=-1)
    worst = edges.max(axis=-1)
    return worst, worst.copy(), h3, edges


@cache
def leader_frame() -> Callable[..., tuple[FloatArray, ...]]:
    """(2), (6): F's state (x, y, beta) in L's frame from the two global poses.

    f(x_L, y_L, theta_L, x_F, y_F, theta_F), generated from
    :func:`viscert.models.kinematics.rotation_minus`; takes floats or arrays alike.
    """
    from viscert.models.kinematics import rotation_minus

    xL, yL, thL, xF, yF, thF = sp.symbols("x_L y_L theta_L x_F y_F theta_F", real=True)
    r = rotation_minus(thL) * sp.Matrix([xF - xL, yF - yL])
    return sp.lambdify([xL, yL, thL, xF, yF, thF], (r[0], r[1], thF - thL), modules="numpy")


@cache
def cartesian_to_polar() -> Callable[..., tuple[FloatArray, ...]]:
    """(rho, theta, phi) of F's state (x, y, beta) in L's frame, generated from
    :func:`viscert.models.kinematics.polar_of_cartesian` (theta in (-pi, pi], phi wrapped)."""
    from viscert.models.kinematics import polar_of_cartesian

    return to_numpy(polar_of_cartesian(), s.CARTESIAN_STATE)
