"""The leader's per-cell field (17): inward on the non-exit faces, reaching the exit midpoint."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import cast

import numpy as np
import pytest
import sympy as sp
from viscert.models.dipolar import dipolar_field
from viscert.models.errors import ParameterError
from viscert.models.leader_plan import corner_turn_rate, integral_curve, is_corner, leader_plan
from viscert.models.map_format import default_map

#: Points per face in the dense inward check, and the margin kept from the exit-face line.
FACE_POINTS = 2001
END_MARGIN = 1e-6
#: How close an integral curve must come to the exit midpoint [m].
REACH_TOL = 2e-2


def faces_with_inward_normals(cell, exit_face):
    """Non-exit boundary pieces of the cell, sampled densely, with inward normals."""
    (mx, my), (nx, ny) = exit_face.midpoint, exit_face.normal
    pts, normals = [], []
    for side, n_in in (("east", (-1, 0)), ("west", (1, 0)), ("north", (0, -1)), ("south", (0, 1))):
        face = cell.side(side)
        s = np.linspace(0, 1, FACE_POINTS)
        x = face.start[0] + s * (face.end[0] - face.start[0])
        y = face.start[1] + s * (face.end[1] - face.start[1])
        a = (x - mx) * nx + (y - my) * ny  # coordinate along p; the exit line is a = 0
        keep = a < -END_MARGIN
        pts.append(np.c_[x[keep], y[keep]])
        normals.append(np.tile(n_in, (int(keep.sum()), 1)))
    return np.concatenate(pts), np.concatenate(normals)


@pytest.mark.parametrize("k", [0, 1])
def test_field_points_inwards_on_every_non_exit_face(k) -> None:
    m = default_map()
    leg = leader_plan(m, 3.0).legs[k]
    pts, n_in = faces_with_inward_normals(m.plan_cells[k], leg.exit_face)
    fx, fy = leg.field(pts[:, 0], pts[:, 1])
    assert (fx * n_in[:, 0] + fy * n_in[:, 1] > 0).all()


def test_field_on_the_exit_face_points_back_except_at_the_midpoint() -> None:
    """(10) on a = 0 is -p b^2: into the cell, vanishing only at the midpoint."""
    m = default_map()
    leg = leader_plan(m, 3.0).legs[0]
    y = np.linspace(0, 3, 31)
    fx, fy = leg.field(np.full_like(y, 12.0), y)
    np.testing.assert_allclose(fx, -((y - 1.5) ** 2), atol=1e-12)
    np.testing.assert_allclose(fy, 0.0, atol=1e-12)


def test_field_is_the_symbolic_dipole() -> None:
    m = default_map()
    leg = leader_plan(m, 3.0).legs[1]
    r1 = sp.Matrix([sp.Rational(13, 1) - leg.centre[0], sp.Rational(-2, 1) - leg.centre[1]])
    expected = dipolar_field(r1, sp.Matrix([0, -1]))
    got = leg.field(np.array(13.0), np.array(-2.0))
    exact = cast("Iterable[sp.Expr]", expected)  # sympy's stubs lack Matrix.__iter__
    np.testing.assert_allclose([float(g) for g in got], [float(e) for e in exact], rtol=1e-12)


@pytest.mark.parametrize("k", [0, 1])
def test_integral_curves_reach_the_exit_midpoint(k) -> None:
    m = default_map()
    leg = leader_plan(m, 3.0).legs[k]
    cell = m.plan_cells[k]
    rng = np.random.default_rng(k)
    for _ in range(4):
        start = (
            rng.uniform(cell.x_min + 0.3, cell.x_max - 0.3),
            rng.uniform(cell.y_min + 0.3, cell.y_max - 0.3),
        )
        path = integral_curve(leg, start, length=30.0, steps=1500)
        dist = np.hypot(path[:, 0] - leg.centre[0], path[:, 1] - leg.centre[1])
        assert dist.min() < REACH_TOL
        first = int(np.argmax(dist < REACH_TOL))
        assert cell.contains(path[:first, 0], path[:first, 1]).all()  # never leaves the cell


def test_corner_turn_rate_and_plan_radii() -> None:
    assert corner_turn_rate(-0.7, 0.3, 2.0) == pytest.approx(-0.15)
    m = default_map()
    plan = leader_plan(m, {0: 2.5})
    assert plan.legs[0].turn_radius == 2.5 and plan.legs[1].turn_radius is None
    assert is_corner(plan.legs[0].exit_face, plan.legs[1].exit_face)
    with pytest.raises(ParameterError, match=r"^R_L\[0\]"):
        leader_plan(m, {})
    with pytest.raises(ParameterError, match=r"^R_L"):
        leader_plan(m, -1.0)


def test_paper_turn_sign_agrees_with_the_corner_geometry() -> None:
    """sign(w_L) of the next field at the hand-over is the geometric (right) turn."""
    m = default_map()
    nxt = leader_plan(m, 3.0).legs[1]
    w = nxt.turn_rate(12.0, 1.5, 0.0, m.u_L, m.k_L)
    assert math.copysign(1.0, w) == -1.0


def test_arc_position_is_the_unicycle_on_its_circle() -> None:
    """arc_position against (1) integrated by solve_ivp with w = u / sR, both turn signs."""
    from scipy.integrate import solve_ivp
    from viscert.models.leader_plan import ARC_ARGS, arc_position

    point = sp.lambdify(ARC_ARGS, list(cast("Iterable[sp.Expr]", arc_position())))
    u = 0.3
    for signed_R, theta0, sweep in ((3.4, 0.4, 1.2), (-2.0, -1.0, -2.5)):
        w = u / signed_R
        sol = solve_ivp(
            lambda _t, z, w=w: [u * np.cos(z[2]), u * np.sin(z[2]), w],
            (0.0, sweep / w),
            [1.0, -2.0, theta0],
            rtol=1e-11,
            atol=1e-12,
        )
        x, y, theta = sol.y[:, -1]
        np.testing.assert_allclose(point(1.0, -2.0, theta0, theta, signed_R), [x, y], atol=1e-8)
