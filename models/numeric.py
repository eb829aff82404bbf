"""Numeric forms of the model for one law, generated once and cached.

A :class:`FaceModel` carries, for one face of dK, the affine parts
(c0, c1, c2, b_u, b_w) of hdot as a numpy callable and a CasADi Function of
(free face coordinates..., scenario constants...); the CasADi form is built on first use, so
that CasADi is not imported by a certifier run that never needs it. :func:`closed_loop_rhs` is the
Cartesian closed loop (7) + (12) for simulations.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import sympy as sp
from viscert.models import symbols as s
from viscert.models.closed_loop import cartesian_closed_loop
from viscert.models.codegen import FloatArray, to_casadi, to_numpy
from viscert.models.footprint import Footprint
from viscert.models.lie import AffineSplit, face_split
from viscert.models.parameters import LawKind, Scenario
from viscert.models.visibility import Constraint, Face, boundary_faces, cartesian_constraints

if TYPE_CHECKING:  # CasADi is built on first use of FaceModel.casadi_parts (only tests use it)
    import casadi as ca

#: Ulps each face bound is moved outward (a libm cos/division error is below 2 ulps).
BOUND_ULPS = 4
#: Scenarios whose face bounds and scenario vector are kept per process (both are values).
CACHED_SCENARIOS = 256


@dataclass(frozen=True)
class FaceModel:
    """One face of dK with the generated numeric forms of its affine split."""

    face: Face
    split: AffineSplit
    #: The symbolic arguments of the generated functions: free coordinates, then scenario.
    args: tuple[sp.Symbol, ...]
    parts: Callable[..., tuple[FloatArray, ...]]

    @property
    def casadi_parts(self) -> ca.Function:
        """The same parts as a CasADi Function of ``args``, built (and cached) on first use."""
        return _casadi_parts(self.face, self.split, self.args)

    @property
    def free(self) -> tuple[sp.Symbol, ...]:
        return tuple(v for v, _, _ in self.face.free)

    def bounds(self, scenario: Scenario) -> tuple[tuple[float, float], ...]:
        """Numeric (lo, hi) of every free coordinate for ``scenario``, rounded outward.

        The bounds are computed in floating point (pi, L_s cos(alpha), ...), so each is moved
        a few ulps outward: the boxes then cover the whole face, which soundness needs
        (tests/test_model.py checks it against 50-digit values).
        """
        return _face_bounds(self.face, scenario)

    def point(self, free_values: FloatArray, scenario: Scenario) -> dict[str, float]:
        """The polar state (rho, theta, phi) of a face point."""
        values = scenario_subs(scenario)
        values.update(dict(zip(self.free, (float(v) for v in free_values), strict=True)))
        state = self.face.point({v: cast(sp.Expr, values[v]) for v in self.free})
        subs = cast(Any, values)  # sympy's stubs do not take a dict of floats
        return {str(k): float(sp.sympify(state[k]).subs(subs)) for k in s.POLAR_STATE}


@lru_cache(maxsize=CACHED_SCENARIOS)
def _face_bounds(face: Face, scenario: Scenario) -> tuple[tuple[float, float], ...]:
    """:meth:`FaceModel.bounds`, once per face and scenario (values: both are frozen)."""
    flat = _bounds_function(face)(*scenario_vector(scenario))
    out = []
    for i, (_, lo_expr, hi_expr) in enumerate(face.free):
        lo = _outward(float(flat[2 * i]), lo_expr, -np.inf)
        hi = _outward(float(flat[2 * i + 1]), hi_expr, np.inf)
        out.append((lo, hi))
    return tuple(out)


def _outward(value: float, expr: sp.Expr, direction: float) -> float:
    """``value`` moved BOUND_ULPS towards ``direction`` unless ``expr`` is exactly it.

    A bound that is an exactly representable number (0, 1) carries no rounding error and
    stays as it is (rho >= 0 stays rho >= 0); any computed bound is widened.
    """
    if expr.is_Rational and sp.Rational(value) == expr:
        return value
    for _ in range(BOUND_ULPS):
        value = float(np.nextafter(value, direction))
    return value


def _casadi_name(label: str) -> str:
    """A valid CasADi function name (letters, digits, single underscores) for ``label``."""
    spelled = label.replace("+", "p").replace("-", "m").replace("|", "abs").replace("<=", "le")
    name = re.sub(r"[^A-Za-z0-9]+", "_", spelled).strip("_")
    return name if name[:1].isalpha() else "f_" + name


@cache
def _bounds_function(face: Face) -> Callable[..., tuple[FloatArray, ...]]:
    """The face's coordinate bounds (lo0, hi0, lo1, hi1, ...) as a function of the scenario."""
    flat = [bound for _, lo, hi in face.free for bound in (lo, hi)]
    return to_numpy(flat, s.SCENARIO)


def scenario_subs(scenario: Scenario) -> dict[sp.Symbol, float]:
    """sympy substitution of every scenario symbol."""
    named = scenario.symbol_values()
    return {sym: named[str(sym)] for sym in s.SCENARIO}


@lru_cache(maxsize=CACHED_SCENARIOS)
def scenario_vector(scenario: Scenario) -> tuple[float, ...]:
    """Scenario constants in the order of :data:`viscert.models.symbols.SCENARIO` (once per
    scenario: a certificate asks twice per face, ~0.1 ms each)."""
    named = scenario.symbol_values()
    return tuple(named[name] for name in _SCENARIO_NAMES)


#: The names of :data:`viscert.models.symbols.SCENARIO` (``str`` of a symbol runs sympy's
#: printer: ~60 us a symbol, a third of a millisecond-certificate's budget).
_SCENARIO_NAMES = tuple(sym.name for sym in s.SCENARIO)


@cache
def face_model(kind: LawKind, face: Face) -> FaceModel:
    """Generated numeric forms of the affine split of hdot on ``face``."""
    return split_model(face, face_split(kind, face))


@cache
def split_model(face: Face, split: AffineSplit) -> FaceModel:
    """Numeric forms of an arbitrary affine split over the region ``face`` parametrises."""
    args = tuple(v for v, _, _ in face.free) + s.SCENARIO
    return FaceModel(face=face, split=split, args=args, parts=to_numpy(split.parts(), args))


@cache
def _casadi_parts(face: Face, split: AffineSplit, args: tuple[sp.Symbol, ...]) -> ca.Function:
    """The CasADi Function of a split (see :attr:`FaceModel.casadi_parts`)."""
    return to_casadi(_casadi_name(face.name), split.parts(), args)


@cache
def face_models(kind: LawKind, include_collision: bool = True) -> tuple[FaceModel, ...]:
    """Generated numeric forms of every face of dK for ``kind``."""
    return tuple(face_model(kind, face) for face in boundary_faces(include_collision))


def scenario_face_models(scenario: Scenario) -> tuple[FaceModel, ...]:
    """The face models of the scenario's K: the paper's triangle, or its footprint's faces."""
    if scenario.footprint is None:
        return face_models(scenario.law.kind, scenario.include_collision)
    return footprint_face_models(scenario.law.kind, scenario.footprint, scenario.collision_mode)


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


def polar_to_cartesian(
    rho: FloatArray | float, theta: FloatArray | float, phi: FloatArray | float
) -> tuple[FloatArray, ...]:
    """(x, y, beta) of a polar state; beta = theta + pi - phi wrapped to (-pi, pi]."""
    beta = np.pi - np.mod(-theta + phi, 2.0 * np.pi)
    return rho * np.cos(theta), rho * np.sin(theta), beta
