"""The symbolic model against independent oracles.

(a) the kinematics derived from (1)-(4) equal the printed (7);
(b) hdot_k is affine in v_L and in (k1, k2) -- symbolically, for all three laws -- and the
    generated affine split recombines to hdot;
(c) property tests over random scenarios and boundary states: generated numpy, CasADi and
    sympy forms agree; the polar face hdot equals the Cartesian (13) grad h . qdot; hdot
    equals a central difference of h along the simulated closed loop; face points lie on
    their face; the line-of-sight closed forms hold.

Points closer than a guard distance to a switching surface (an argument of sign, Abs, a jump
of wrap, or a zero of the dipolar field) are left out: there the derivative is not defined.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable
from functools import cache
from typing import cast

import numpy as np
import pytest
import sympy as sp
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from viscert.invariance.robust import robust_margin
from viscert.models import symbols as s
from viscert.models.closed_loop import polar_closed_loop
from viscert.models.codegen import FloatArray, numpy_wrap, to_numpy
from viscert.models.kinematics import derive_relative_dynamics, relative_dynamics
from viscert.models.lie import cartesian_hdot, polar_hdot
from viscert.models.numeric import (
    FaceModel,
    closed_loop_rhs,
    constraint_values,
    face_models,
    polar_to_cartesian,
    scenario_vector,
)
from viscert.models.parameters import (
    FollowerLaw,
    Formation,
    Gains,
    LawKind,
    LeaderBounds,
    Scenario,
    Sensor,
    default_scenario,
)
from viscert.models.visibility import Constraint, boundary_faces, cartesian_constraints

#: Generated forms of one expression (numpy vs CasADi vs sympy): rounding only.
CODEGEN_RTOL = 1e-9
CODEGEN_ATOL = 1e-9
#: Two different symbolic routes to the same number (polar vs Cartesian, split vs hdot).
ROUTE_RTOL = 1e-8
ROUTE_ATOL = 1e-8
#: A face point's active constraint value: rounding of trig functions of O(10) m.
ON_FACE_ATOL = 1e-9
#: Central difference along the simulated loop: O(dt^2) truncation, O(eps/dt) rounding.
FD_DT = 1e-5
FD_RTOL = 1e-5
FD_ATOL = 1e-6
#: Least distance from a switching surface for a point to count as smooth.
GUARD = 1e-3
#: ... and for the simulation, which moves the state by |qdot| dt during the difference.
FD_GUARD = 1e-2
#: Points per face per example (vectorised evaluation).
BATCH = 24
#: Examples of the vectorised property tests: each covers every face with BATCH points.
VECTORISED = settings(max_examples=10)
#: Theta grid for the worst case over the leader heading; contains 0 and +-pi exactly.
THETA_GRID = np.linspace(-np.pi, np.pi, 721)

KINDS = tuple(LawKind)
CART_ARGS: tuple[sp.Symbol, ...] = (*s.CARTESIAN_STATE, *s.LEADER_INPUT, *s.SCENARIO)
AFFINE_VARS: tuple[sp.Symbol, ...] = (s.k1, s.k2, s.u_L, s.w_L)
#: The constraints of K, in the order of constraint_values(): (h1, h2, h3).
CONSTRAINTS = tuple(cartesian_constraints())


# ----------------------------------------------------------------------------- helpers


class ExactWrap(sp.Function):
    """wrap() that reduces numbers exactly; see :func:`test_wrap_reduces_numbers` (bug)."""

    @classmethod
    def eval(cls, arg: sp.Expr) -> sp.Expr | None:
        if arg.is_number:
            return arg - 2 * sp.pi * sp.ceiling((arg - sp.pi) / (2 * sp.pi))
        return None


def _entries(m: sp.Matrix) -> Iterable[sp.Expr]:
    """A matrix's entries in row-major order (sympy's stubs lack Matrix.__iter__)."""
    return cast("Iterable[sp.Expr]", m)


def sympy_value(expr: sp.Expr, values: dict[sp.Symbol, float]) -> float:
    """Evaluate ``expr`` with sympy at ``values`` (30-digit floats), no code generation."""
    exact = {k: sp.Float(repr(float(v)), 30) for k, v in values.items()}
    exact_expr = cast(sp.Expr, expr.replace(s.wrap, ExactWrap).xreplace(exact))
    return float(exact_expr.evalf(25))


def guard_exprs(exprs: list[sp.Expr]) -> list[sp.Expr]:
    """Distances to the switching surfaces of ``exprs``: |sign arg|, |Abs arg|, wrap jumps,
    |atan2 args| (the dipolar field's zero); all must be positive where hdot is smooth."""
    found: set[sp.Expr] = set()
    for expr in exprs:
        for node in sp.preorder_traversal(expr):
            if isinstance(node, sp.sign | sp.Abs):
                found.add(sp.Abs(node.args[0]))
            elif isinstance(node, s.wrap):
                found.add(sp.pi - sp.Abs(s.wrap(node.args[0])))
            elif isinstance(node, sp.atan2):
                y, x = cast(tuple[sp.Expr, sp.Expr], node.args)
                found.add(sp.sqrt(y**2 + x**2))
    return sorted(found, key=sp.default_sort_key) or [sp.Integer(1)]


def guard_fn(exprs: list[sp.Expr], args: tuple[sp.Symbol, ...]) -> Callable[..., FloatArray]:
    """Elementwise least distance to a switching surface of ``exprs``."""
    fn = to_numpy(guard_exprs(exprs), args)

    def least(*values: FloatArray | float) -> FloatArray:
        return np.min(np.stack(fn(*values)), axis=0)

    return least


@cache
def models_of(kind: LawKind) -> tuple[FaceModel, ...]:
    return face_models(kind)


@cache
def face_state_fn(kind: LawKind, index: int) -> Callable[..., tuple[FloatArray, ...]]:
    """(rho, theta, phi) of a face point, vectorised, from the face parametrisation."""
    fm = models_of(kind)[index]
    state = fm.face.point({v: v for v in fm.free})
    return to_numpy([sp.sympify(state[k]) for k in s.POLAR_STATE], fm.args)


@cache
def polar_guard(kind: LawKind, index: int) -> Callable[..., FloatArray]:
    fm = models_of(kind)[index]
    return guard_fn(list(fm.split.parts()), fm.args)


@cache
def cartesian_hdot_fn(kind: LawKind, constraint: Constraint) -> Callable[..., tuple]:
    return to_numpy([cartesian_hdot(kind, constraint)], CART_ARGS)


@cache
def cartesian_guard(kind: LawKind, constraint: Constraint) -> Callable[..., FloatArray]:
    return guard_fn([cartesian_hdot(kind, constraint)], CART_ARGS)


@cache
def sympy_parts(kind: LawKind, index: int) -> tuple[sp.Expr, ...]:
    parts = models_of(kind)[index].split.parts()
    return tuple(cast(sp.Expr, p.replace(s.wrap, ExactWrap)) for p in parts)


def face_hdot(parts: tuple[FloatArray, ...], k1: float, k2: float, u_L, w_L) -> FloatArray:
    c0, c1, c2, b_u, b_w = parts
    return c0 + k1 * c1 + k2 * c2 + b_u * u_L + b_w * w_L


def sample_face(
    fm: FaceModel, scenario: Scenario, rng: np.random.Generator, n: int
) -> tuple[FloatArray, ...]:
    """``n`` uniform points of the face's free box."""
    return tuple(rng.uniform(lo, hi, n) for lo, hi in fm.bounds(scenario))


def leader_inputs(
    scenario: Scenario, rng: np.random.Generator, n: int
) -> tuple[FloatArray, FloatArray]:
    lo, hi = scenario.leader.u_L_interval
    w = scenario.leader.w_LM
    return rng.uniform(lo, hi, n), rng.uniform(-w, w, n)


# ----------------------------------------------------------------------------- strategies


@st.composite
def scenarios(draw: st.DrawFn, kind: LawKind) -> Scenario:
    """Valid scenarios by construction: r_d inside [2 r_0, L_s cos alpha)."""
    alpha = draw(st.floats(0.2, 1.2))
    L_s = draw(st.floats(2.0, 10.0))
    r_0 = draw(st.floats(0.05, 0.3))
    front = L_s * math.cos(alpha)
    r_d = 2 * r_0 + draw(st.floats(0.0, 0.95)) * (front - 2 * r_0)
    gamma = draw(st.floats(-0.9, 0.9)) * alpha
    return Scenario(
        formation=Formation(r_0=r_0, r_d=r_d, sensor=Sensor(alpha=alpha, L_s=L_s)),
        leader=LeaderBounds(
            u_LM=draw(st.floats(0.1, 2.0)),
            w_LM=draw(st.floats(0.0, 1.0)),
            forward_only=draw(st.booleans()),
        ),
        gains=Gains(k1=draw(st.floats(0.1, 5.0)), k2=draw(st.floats(0.1, 5.0))),
        law=FollowerLaw(kind, gamma),
    )


seeds = st.integers(0, 2**32 - 1)


# ----------------------------------------------------------------------------- (a) kinematics


def printed_eq7() -> sp.Matrix:
    """(7) typed from the paper: f(q) v_F + g(q) v_L."""
    f = sp.Matrix([[sp.cos(s.beta), 0], [sp.sin(s.beta), 0], [0, 1]])
    g = sp.Matrix([[-1, s.y], [0, -s.x], [0, -1]])
    return f * sp.Matrix([s.u_F, s.w_F]) + g * sp.Matrix([s.u_L, s.w_L])


def test_derived_kinematics_equal_printed_eq7() -> None:
    derived = derive_relative_dynamics()
    assert sp.simplify(derived - printed_eq7()) == sp.zeros(3, 1)
    assert sp.simplify(relative_dynamics() - printed_eq7()) == sp.zeros(3, 1)


def test_derived_kinematics_are_not_trivially_equal() -> None:
    """The comparison can fail: a sign flip of the w_L coupling is detected."""
    wrong = printed_eq7() + sp.Matrix([0, 2 * s.x * s.w_L, 0])
    assert sp.simplify(derive_relative_dynamics() - wrong) != sp.zeros(3, 1)


# ----------------------------------------------------------------------------- (b) affinity


def _face_hdot_expr(kind: LawKind, fm: FaceModel) -> sp.Expr:
    """hdot on the face, built from polar_hdot independently of face_split's bookkeeping."""
    hdot = polar_hdot(kind, fm.face.h)
    fixed = dict(fm.face.fixed)
    if s.rho in fixed:
        hdot = cast(sp.Expr, hdot.subs(s.rho, fixed[s.rho]))
    if s.phi in fixed:
        hdot = cast(sp.Expr, hdot.subs(s.phi, fixed[s.phi]))
    return hdot


def _assert_zero(expr: sp.Expr, what: str) -> None:
    # sympy's diff of a structurally affine tree is the literal 0; simplify only otherwise.
    assert expr == 0 or sp.simplify(expr) == 0, what


@pytest.mark.parametrize("kind", KINDS, ids=lambda k: k.value)
def test_hdot_second_derivatives_vanish(kind: LawKind) -> None:
    """Symbolic, for every law including the fixed one: all 10 second derivatives in
    (k1, k2, u_L, w_L), mixed ones included, of every face hdot and of the Cartesian (13)."""
    for fm in models_of(kind):
        hdot = _face_hdot_expr(kind, fm)
        for a, b in itertools.combinations_with_replacement(AFFINE_VARS, 2):
            _assert_zero(sp.diff(hdot, a, b), f"{fm.face.name}: d2/d{a}d{b}")
    for constraint in CONSTRAINTS:
        hdot = cartesian_hdot(kind, constraint)
        for a, b in itertools.combinations_with_replacement(AFFINE_VARS, 2):
            _assert_zero(sp.diff(hdot, a, b), f"cartesian {constraint}: d2/d{a}d{b}")


@pytest.mark.parametrize("kind", KINDS, ids=lambda k: k.value)
def test_split_parts_are_free_of_gains_and_leader_input(kind: LawKind) -> None:
    for fm in models_of(kind):
        for part in fm.split.parts():
            assert not part.free_symbols & set(AFFINE_VARS), fm.face.name


@cache
def _face_hdot_fn(kind: LawKind, index: int) -> Callable[..., tuple]:
    fm = models_of(kind)[index]
    return to_numpy([_face_hdot_expr(kind, fm)], (*fm.args, s.u_L, s.w_L))


@pytest.mark.parametrize("kind", KINDS, ids=lambda k: k.value)
@VECTORISED
@given(data=st.data(), seed=seeds)
def test_affine_split_recombines_to_hdot(kind: LawKind, data: st.DataObject, seed: int) -> None:
    scenario = data.draw(scenarios(kind))
    rng = np.random.default_rng(seed)
    vec = scenario_vector(scenario)
    k1, k2 = scenario.gains.k1, scenario.gains.k2
    for i, fm in enumerate(models_of(kind)):
        free = sample_face(fm, scenario, rng, BATCH)
        u_L, w_L = leader_inputs(scenario, rng, BATCH)
        ok = polar_guard(kind, i)(*free, *vec) > GUARD
        (direct,) = _face_hdot_fn(kind, i)(*free, *vec, u_L, w_L)
        split = face_hdot(fm.parts(*free, *vec), k1, k2, u_L, w_L)
        assert_allclose(split[ok], direct[ok], rtol=ROUTE_RTOL, atol=ROUTE_ATOL)


# ----------------------------------------------------------------------------- (c) codegen


# Face names come from the (cheap) face list: collection does not generate code.
FACE_CASES = [(kind, i) for kind in KINDS for i in range(len(boundary_faces()))]


@pytest.mark.parametrize(
    ("kind", "index"),
    FACE_CASES,
    ids=[f"{k.value}-{boundary_faces()[i].name}" for k, i in FACE_CASES],
)
@settings(max_examples=3)
@given(data=st.data(), seed=seeds)
def test_numpy_casadi_sympy_agree(
    kind: LawKind, index: int, data: st.DataObject, seed: int
) -> None:
    scenario = data.draw(scenarios(kind))
    rng = np.random.default_rng(seed)
    vec = scenario_vector(scenario)
    fm = models_of(kind)[index]
    free = sample_face(fm, scenario, rng, BATCH)
    ok = polar_guard(kind, index)(*free, *vec) > GUARD
    assume(ok.any())
    numpy_parts = np.stack(fm.parts(*free, *vec))
    mapped = fm.casadi_parts.map(BATCH)
    casadi_parts = np.vstack(
        [np.asarray(p).ravel() for p in mapped(*free, *(np.full(BATCH, v) for v in vec))]
    )
    assert_allclose(casadi_parts[:, ok], numpy_parts[:, ok], rtol=CODEGEN_RTOL, atol=CODEGEN_ATOL)
    j = int(np.flatnonzero(ok)[0])
    values = dict(zip(fm.args, [*(f[j] for f in free), *vec], strict=True))
    exact = [sympy_value(p, values) for p in sympy_parts(kind, index)]
    assert_allclose(numpy_parts[:, j], exact, rtol=CODEGEN_RTOL, atol=CODEGEN_ATOL)


# ----------------------------------------------------------------------------- (c) geometry


@VECTORISED
@given(data=st.data(), seed=seeds)
def test_face_points_lie_on_their_face(data: st.DataObject, seed: int) -> None:
    """The faces are the same for every law; the active h is 0 and the others <= 0."""
    kind = LawKind.LOS
    scenario = data.draw(scenarios(kind))
    rng = np.random.default_rng(seed)
    vec = scenario_vector(scenario)
    h = constraint_values()
    for i, fm in enumerate(models_of(kind)):
        free = sample_face(fm, scenario, rng, BATCH)
        rho, theta, phi = face_state_fn(kind, i)(*free, *vec)
        values = np.stack(h(*polar_to_cartesian(rho, theta, phi), *vec))
        active = CONSTRAINTS.index(fm.face.constraint)
        assert_allclose(values[active], 0.0, atol=ON_FACE_ATOL, rtol=0.0)
        assert np.all(values <= ON_FACE_ATOL), fm.face.name
        if i == seed % len(models_of(kind)):  # the per-point API gives the same state
            point = fm.point(np.array([f[0] for f in free]), scenario)
            assert_allclose(
                [point["rho"], point["theta"], point["phi"]],
                [rho[0], theta[0], phi[0]],
                rtol=CODEGEN_RTOL,
                atol=CODEGEN_ATOL,
            )


def test_polar_to_cartesian_inverts_the_bearing() -> None:
    rng = np.random.default_rng(7)
    rho, theta, phi = (
        rng.uniform(0.1, 5, 50),
        rng.uniform(-np.pi, np.pi, 50),
        rng.uniform(-1, 1, 50),
    )
    x, y, beta = polar_to_cartesian(rho, theta, phi)
    assert np.all((-np.pi < beta) & (beta <= np.pi))
    assert_allclose(np.hypot(x, y), rho, rtol=CODEGEN_RTOL, atol=CODEGEN_ATOL)
    bearing = numpy_wrap(np.arctan2(-y, -x) - beta)
    assert_allclose(bearing, phi, rtol=CODEGEN_RTOL, atol=CODEGEN_ATOL)


# ----------------------------------------------------------------------------- (c) polar vs (13)


@pytest.mark.parametrize("kind", KINDS, ids=lambda k: k.value)
@VECTORISED
@given(data=st.data(), seed=seeds)
def test_polar_face_hdot_equals_cartesian_gradient(
    kind: LawKind, data: st.DataObject, seed: int
) -> None:
    scenario = data.draw(scenarios(kind))
    rng = np.random.default_rng(seed)
    vec = scenario_vector(scenario)
    k1, k2 = scenario.gains.k1, scenario.gains.k2
    checked = 0
    for i, fm in enumerate(models_of(kind)):
        free = sample_face(fm, scenario, rng, BATCH)
        u_L, w_L = leader_inputs(scenario, rng, BATCH)
        polar = face_hdot(fm.parts(*free, *vec), k1, k2, u_L, w_L)
        cart_state = polar_to_cartesian(*face_state_fn(kind, i)(*free, *vec))
        (cart,) = cartesian_hdot_fn(kind, fm.face.constraint)(*cart_state, u_L, w_L, *vec)
        ok = (polar_guard(kind, i)(*free, *vec) > GUARD) & (
            cartesian_guard(kind, fm.face.constraint)(*cart_state, u_L, w_L, *vec) > GUARD
        )
        assert_allclose(polar[ok], cart[ok], rtol=ROUTE_RTOL, atol=ROUTE_ATOL, err_msg=fm.face.name)
        checked += int(ok.sum())
    assert checked > 0


# ----------------------------------------------------------------------------- (c) simulation


def rk4_step(rhs: Callable[..., tuple], q: FloatArray, dt: float, extra: tuple) -> FloatArray:
    """One classical Runge-Kutta step of qdot = rhs(q, *extra), vectorised over columns."""

    def f(state: FloatArray) -> FloatArray:
        return np.stack(rhs(*state, *extra))

    a = f(q)
    b = f(q + 0.5 * dt * a)
    c = f(q + 0.5 * dt * b)
    d = f(q + dt * c)
    return q + dt / 6.0 * (a + 2 * b + 2 * c + d)


@pytest.mark.parametrize("kind", KINDS, ids=lambda k: k.value)
@VECTORISED
@given(data=st.data(), seed=seeds)
def test_hdot_equals_central_difference_along_simulation(
    kind: LawKind, data: st.DataObject, seed: int
) -> None:
    """(h(q(dt)) - h(q(-dt))) / 2 dt, q integrated by RK4 with a fixed leader input from a
    point of dK, equals the face hdot at the point."""
    scenario = data.draw(scenarios(kind))
    rng = np.random.default_rng(seed)
    vec = scenario_vector(scenario)
    k1, k2 = scenario.gains.k1, scenario.gains.k2
    rhs = closed_loop_rhs(kind)
    h = constraint_values()
    checked = 0
    for i, fm in enumerate(models_of(kind)):
        free = sample_face(fm, scenario, rng, BATCH)
        u_L, w_L = leader_inputs(scenario, rng, BATCH)
        q0 = np.stack(polar_to_cartesian(*face_state_fn(kind, i)(*free, *vec)))
        ok = (polar_guard(kind, i)(*free, *vec) > FD_GUARD) & (
            cartesian_guard(kind, fm.face.constraint)(*q0, u_L, w_L, *vec) > FD_GUARD
        )
        if not ok.any():
            continue
        extra = (u_L[ok], w_L[ok], *vec)
        forward = rk4_step(rhs, q0[:, ok], FD_DT, extra)
        backward = rk4_step(rhs, q0[:, ok], -FD_DT, extra)
        active = CONSTRAINTS.index(fm.face.constraint)
        fd = (h(*forward, *vec)[active] - h(*backward, *vec)[active]) / (2 * FD_DT)
        expected = face_hdot(tuple(p[ok] for p in fm.parts(*free, *vec)), k1, k2, u_L[ok], w_L[ok])
        assert_allclose(fd, expected, rtol=FD_RTOL, atol=FD_ATOL, err_msg=fm.face.name)
        checked += int(ok.sum())
    assert checked > 0


# ----------------------------------------------------------------------------- closed forms


def test_los_bearing_rate_is_symbolically_minus_k2_phi_plus_w_L() -> None:
    phi_dot = polar_closed_loop(LawKind.LOS).rates[2]
    assert sp.simplify(phi_dot - (-s.k2 * s.phi + s.w_L)) == 0


def test_los_measured_bearing_rate_is_free_of_w_L() -> None:
    """Without feed-forward w_F = k2 phi does not see w_L, and neither does phidot: the
    leader's turn rotates F's position and heading in L's frame alike."""
    phi_dot = polar_closed_loop(LawKind.LOS_MEASURED).rates[2]
    assert sp.simplify(sp.diff(phi_dot, s.w_L)) == 0
    assert sp.simplify(sp.diff(polar_closed_loop(LawKind.LOS).rates[2], s.w_L)) == 1


def _cartesian_bearing_rate(kind: LawKind, q: FloatArray, u_L, w_L, vec) -> FloatArray:
    """d/dt (atan2(-y, -x) - beta) from the simulated Cartesian closed loop."""
    x, y, _ = q
    xdot, ydot, betadot = closed_loop_rhs(kind)(*q, u_L, w_L, *vec)
    return (x * ydot - y * xdot) / (x**2 + y**2) - betadot


@VECTORISED
@given(data=st.data(), seed=seeds)
def test_bearing_rates_from_the_cartesian_loop(data: st.DataObject, seed: int) -> None:
    """LOS: phidot = -k2 phi + w_L; LOS_MEASURED: phidot does not change with w_L."""
    scenario = data.draw(scenarios(LawKind.LOS))
    rng = np.random.default_rng(seed)
    vec = scenario_vector(scenario)
    alpha = scenario.sensor.alpha
    rho = rng.uniform(0.1, scenario.sensor.L_s, BATCH)
    theta = rng.uniform(-np.pi, np.pi, BATCH)
    phi = rng.uniform(-alpha, alpha, BATCH)
    q = np.stack(polar_to_cartesian(rho, theta, phi))
    u_L, w_L = leader_inputs(scenario, rng, BATCH)
    los = _cartesian_bearing_rate(LawKind.LOS, q, u_L, w_L, vec)
    assert_allclose(los, -scenario.gains.k2 * phi + w_L, rtol=ROUTE_RTOL, atol=ROUTE_ATOL)
    measured = [
        _cartesian_bearing_rate(LawKind.LOS_MEASURED, q, u_L, w, vec) for w in (w_L, -w_L, 0 * w_L)
    ]
    assert_allclose(measured[1], measured[0], rtol=ROUTE_RTOL, atol=ROUTE_ATOL)
    assert_allclose(measured[2], measured[0], rtol=ROUTE_RTOL, atol=ROUTE_ATOL)


@VECTORISED
@given(data=st.data(), seed=seeds)
def test_los_side_faces_closed_form(data: st.DataObject, seed: int) -> None:
    """On phi = +-alpha, hdot1 = -k2 alpha +- w_L for every rho, theta and u_L."""
    scenario = data.draw(scenarios(LawKind.LOS))
    rng = np.random.default_rng(seed)
    vec = scenario_vector(scenario)
    k1, k2, alpha = scenario.gains.k1, scenario.gains.k2, scenario.sensor.alpha
    sides = [fm for fm in models_of(LawKind.LOS) if fm.face.constraint is Constraint.H1]
    assert len(sides) == 6  # two side faces and four corners
    for fm in sides:
        sign = 1.0 if fm.face.name.startswith(("side+", "corner+")) else -1.0
        free = sample_face(fm, scenario, rng, BATCH)
        u_L, w_L = leader_inputs(scenario, rng, BATCH)
        hdot = face_hdot(fm.parts(*free, *vec), k1, k2, u_L, w_L)
        assert_allclose(hdot, -k2 * alpha + sign * w_L, rtol=ROUTE_RTOL, atol=ROUTE_ATOL)


@VECTORISED
@given(data=st.data())
def test_los_front_face_robust_worst_case(data: st.DataObject) -> None:
    """max over theta and the leader box of hdot2 on the front face equals
    -(k1 e + u_LM) cos(phi) + u_LM + D |tan phi| (k2 |phi| + w_LM) / cos(phi),
    e = D / cos(phi) - r_d, D = L_s cos(alpha)."""
    scenario = data.draw(scenarios(LawKind.LOS))
    leader = LeaderBounds(scenario.leader.u_LM, scenario.leader.w_LM, forward_only=False)
    vec = scenario_vector(scenario)
    k1, k2, alpha = scenario.gains.k1, scenario.gains.k2, scenario.sensor.alpha
    (front,) = [fm for fm in models_of(LawKind.LOS) if fm.face.name == "front"]
    phi = np.linspace(-alpha, alpha, 41)
    grid_phi, grid_theta = np.meshgrid(phi, THETA_GRID, indexing="ij")
    margin = robust_margin(front.parts(grid_phi, grid_theta, *vec), k1, k2, leader)
    worst = margin.max(axis=1)
    D = scenario.sensor.front_distance
    e = D / np.cos(phi) - scenario.formation.r_d
    u_LM, w_LM = leader.u_LM, leader.w_LM
    closed = (
        -(k1 * e + u_LM) * np.cos(phi)
        + u_LM
        + D * np.abs(np.tan(phi)) * (k2 * np.abs(phi) + w_LM) / np.cos(phi)
    )
    assert_allclose(worst, closed, rtol=ROUTE_RTOL, atol=ROUTE_ATOL)


# ----------------------------------------------------------------------------- wrap at points


def test_wrap_accepts_numeric_expressions() -> None:
    assert s.wrap(sp.pi / 2) == sp.pi / 2


def test_wrap_reduces_numbers() -> None:
    wrapped = cast(sp.Expr, s.wrap(sp.Float(4.0)))  # sympy types Function() as a class
    assert_allclose(float(wrapped.evalf()), 4.0 - 2 * math.pi, rtol=0, atol=1e-15)


def test_sympy_evaluates_constraints_at_a_point() -> None:
    h1 = cartesian_constraints()[Constraint.H1]
    value = h1.subs({s.x: -2, s.y: 1, s.beta: 0, s.alpha: sp.Rational(1, 2)})
    assert_allclose(float(value), math.atan(0.5) - 0.5, rtol=0, atol=1e-15)


def test_constraint_values_are_h1_h2_h3() -> None:
    """Regression: constraint_values() once iterated over every Constraint member, including
    the ultimate-set ones that cartesian_constraints() does not define (KeyError)."""
    rng = np.random.default_rng(3)
    vec = scenario_vector(default_scenario())
    q = (rng.uniform(-4, 4, 50), rng.uniform(-4, 4, 50), rng.uniform(-np.pi, np.pi, 50))
    got = np.stack(constraint_values()(*q, *vec))
    h = cartesian_constraints()
    want = np.stack(
        to_numpy([h[c] for c in CONSTRAINTS], (*s.CARTESIAN_STATE, *s.SCENARIO))(*q, *vec)
    )
    assert got.shape == (3, 50)
    assert_allclose(got, want, rtol=CODEGEN_RTOL, atol=CODEGEN_ATOL)
    # By hand: F 2 m straight behind L, looking at it (phi = 0).
    scenario = default_scenario()
    at = np.stack(constraint_values()(-2.0, 0.0, 0.0, *vec))
    expected = [
        -scenario.sensor.alpha,
        2.0 - scenario.sensor.front_distance,
        2 * scenario.formation.r_0 - 2.0,
    ]
    assert_allclose(at, expected, rtol=CODEGEN_RTOL, atol=CODEGEN_ATOL)


def test_face_bounds_cover_the_exact_face() -> None:
    """FaceModel.bounds rounds outward: every box search covers the whole face (soundness)."""
    from viscert.models.numeric import scenario_subs

    for kind in LawKind:
        base = default_scenario()
        for scenario in (base, Scenario(base.formation, base.leader, base.gains, base.law, False)):
            exact: dict[sp.Basic | complex, sp.Basic | complex] = {
                k: sp.Float(v, 50) for k, v in scenario_subs(scenario).items()
            }
            for model in face_models(kind, scenario.include_collision):
                for (lo, hi), (_, lo_expr, hi_expr) in zip(
                    model.bounds(scenario), model.face.free, strict=True
                ):
                    lo_exact = cast(sp.Expr, lo_expr.subs(exact))
                    hi_exact = cast(sp.Expr, hi_expr.subs(exact))
                    assert sp.Float(lo, 50) <= lo_exact.evalf(50)
                    assert sp.Float(hi, 50) >= hi_exact.evalf(50)


@pytest.mark.parametrize("kind", [LawKind.LOS, LawKind.LOS_MEASURED])
def test_jacobian_form_at_a_corner_equals_both_corner_faces(kind: LawKind) -> None:
    """(14): at the corner phi = alpha, r = L_s both rows of J_h qdot equal the corner faces."""
    from viscert.models.lie import jacobian_form
    from viscert.models.visibility import boundary_faces

    scenario = default_scenario()
    vec = scenario_vector(scenario)
    rows = to_numpy(
        list(_entries(jacobian_form(kind))), (*s.CARTESIAN_STATE, *s.LEADER_INPUT, *s.SCENARIO)
    )
    faces = {f.name: f for f in boundary_faces()}
    models = {m.face.name: m for m in face_models(kind)}
    rng = np.random.default_rng(11)
    for theta in rng.uniform(-np.pi, np.pi, 6):
        u_L, w_L = rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3)
        # polar_to_cartesian broadcasts scalars, though annotated for arrays only
        x, y, beta = polar_to_cartesian(scenario.sensor.L_s, theta, scenario.sensor.alpha)  # pyright: ignore[reportArgumentType]
        got = [float(v) for v in rows(x, y, beta, u_L, w_L, *vec)]
        for row, name in ((0, "corner+front:h1"), (1, "corner+front:h2")):
            assert faces[name].constraint.value == f"h{row + 1}"
            c0, c1, c2, b_u, b_w = (float(v) for v in models[name].parts(theta, *vec))
            want = c0 + scenario.gains.k1 * c1 + scenario.gains.k2 * c2 + b_u * u_L + b_w * w_L
            assert_allclose(got[row], want, rtol=1e-9, atol=1e-9)


def test_polar_rates_are_the_derivatives_of_the_polar_definitions() -> None:
    """polar_rates (hand-simplified gradients) equals d/dt of polar_of_cartesian along any
    Cartesian rate, symbolically; the generated cartesian_to_polar inverts polar_to_cartesian."""
    from viscert.models.kinematics import polar_of_cartesian, polar_rates
    from viscert.models.numeric import cartesian_to_polar, polar_to_cartesian

    qdot = sp.Matrix(sp.symbols("xdot ydot betadot", real=True))
    state = sp.Matrix(s.CARTESIAN_STATE)
    # wrap() has derivative 1 where it is continuous: differentiate its argument.
    defs = [d.args[0] if isinstance(d, s.wrap) else d for d in polar_of_cartesian()]
    for rate, definition in zip(_entries(polar_rates(qdot)), defs, strict=True):
        chain = (sp.Matrix([definition]).jacobian(state) * qdot)[0]
        assert sp.simplify(rate - chain) == 0
    rng = np.random.default_rng(7)
    rho = rng.uniform(0.1, 5.0, 200)
    theta = rng.uniform(-np.pi, np.pi, 200)
    phi = rng.uniform(-1.5, 1.5, 200)
    back = cartesian_to_polar()(*polar_to_cartesian(rho, theta, phi))
    assert_allclose(back[0], rho, rtol=1e-13)
    assert_allclose(numpy_wrap(back[1] - theta), 0.0, atol=1e-12)
    assert_allclose(numpy_wrap(back[2] - phi), 0.0, atol=1e-12)


def test_follower_offset_global_inverts_the_leader_frame() -> None:
    """L + follower_offset_global(theta_L) at F's polar state is F's global position again."""
    from viscert.models.kinematics import follower_offset_global
    from viscert.models.numeric import cartesian_to_polar, leader_frame

    th = sp.Symbol("theta_L", real=True)
    back = to_numpy(list(_entries(follower_offset_global(th))), (th, s.rho, s.theta))
    rng = np.random.default_rng(3)
    pose_l, pose_f = rng.uniform(-5.0, 5.0, (2, 3, 100))
    rho, theta, _ = cartesian_to_polar()(*leader_frame()(*pose_l, *pose_f))
    dx, dy = back(pose_l[2], rho, theta)
    assert_allclose(pose_l[0] + dx, pose_f[0], atol=1e-12)
    assert_allclose(pose_l[1] + dy, pose_f[1], atol=1e-12)


def test_polar_constraints_are_the_cartesian_ones() -> None:
    """h1, h2, h3 of polar_constraints at a polar state equal cartesian_constraints at its
    Cartesian state (random points, numpy forms of both)."""
    from viscert.models.visibility import polar_constraints

    order = (Constraint.H1, Constraint.H2, Constraint.H3)
    polar = to_numpy([polar_constraints()[c] for c in order], (*s.POLAR_STATE, *s.SCENARIO))
    cart = to_numpy([cartesian_constraints()[c] for c in order], (*s.CARTESIAN_STATE, *s.SCENARIO))
    rng = np.random.default_rng(5)
    rho, theta = rng.uniform(0.1, 5.0, 200), rng.uniform(-3.1, 3.1, 200)
    phi = rng.uniform(-1.4, 1.4, 200)
    params = scenario_vector(default_scenario())
    got = polar(rho, theta, phi, *params)
    assert_allclose(got, cart(*polar_to_cartesian(rho, theta, phi), *params), atol=1e-12)
