"""Convex camera footprints (issue 14): validation, the paper's triangle as a footprint, and a
dense independent evaluation of hdot on the faces of two other footprints.

The oracle of the dense test is written here: points on the polygon's edges and vertices in
F's camera frame, the state (x, y, beta) built from them, the Cartesian closed loop (7) + (12)
and the edge's affine constraint n . p - c differentiated by the chain rule in numpy. It
shares no code with the faces, the polar Lie derivatives or the interval programs.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from importlib import resources

import numpy as np
import pytest
import sympy as sp
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from viscert.invariance.certificate import Verdict
from viscert.invariance.certify import certify
from viscert.models.errors import ParameterError
from viscert.models.footprint import Footprint, footprint_from_table, paper_triangle
from viscert.models.footprint_faces import edge_forms
from viscert.models.numeric import closed_loop_rhs, scenario_vector
from viscert.models.parameters import FollowerLaw, Gains, LawKind, Scenario, default_scenario

#: The triangle's vertices are L_s cos(alpha) and its tan rounded to float: margins agree to
#: a few ulps of the paper's symbolic faces, not bit for bit.
TRIANGLE_RTOL = 1e-12
TRIANGLE_ATOL = 1e-12
#: Slack of the dense float evaluation against a proved upper bound (float rounding only).
DENSE_ATOL = 1e-9
#: The dense maximum must come this close to the certified margin: the certificate is tight.
TIGHT_ATOL = 0.05
#: Dense points along an edge and headings theta per point.
EDGE_POINTS = 301
HEADINGS = 181

#: The paper's face names and the triangle footprint's (apex, lower-right, upper-right).
PAPER_TO_FOOTPRINT = {
    "side-": "edge0",
    "front": "edge1",
    "side+": "edge2",
    "collision": "collision",
    "corner-front:h1": "vertex1:edge0",
    "corner-front:h2": "vertex1:edge1",
    "corner+front:h1": "vertex2:edge2",
    "corner+front:h2": "vertex2:edge1",
    "corner-collision:h1": "collision-edge0:edge0",
    "corner-collision:h3": "collision-edge0:h3",
    "corner+collision:h1": "collision-edge2:edge2",
    "corner+collision:h3": "collision-edge2:h3",
}


def example(name: str) -> Footprint:
    """A footprint shipped under models/data/."""
    text = resources.files("viscert.models").joinpath(f"data/footprint_{name}.toml").read_text()
    return footprint_from_table(tomllib.loads(text))


# --------------------------------------------------------------------------- validation
BAD_POLYGONS = [
    ([(1.0, 0.0), (2.0, 1.0)], "between 3 and"),
    ([(0.0, 0.0), (3.0, 1.0), (3.0, -1.0)], "counter-clockwise (got clockwise)"),
    ([(0.0, 0.0), (3.0, -1.0), (1.0, 0.0), (3.0, 1.0)], "non-convex or self-intersecting"),
    ([(0.0, 0.0), (1.0, -1.0), (2.0, -2.0), (3.0, 1.0)], "collinear"),
    ([(0.0, 0.0), (3.0, -1.0), (3.0, -1.0), (3.0, 1.0)], "distinct vertices"),
    ([(0.0, 0.0), (3.0, -1.0), (math.nan, 1.0)], "finite"),
    ([(0.0, 0.0), (3.0, -1.0), (math.inf, 1.0)], "finite"),
    ([(0.0, 0.0), (3.0, -1.0), ("a", 1.0)], "a pair [x, y] of numbers"),
    ([(0.0, 0.0), (3.0, -1.0), (True, 1.0)], "a pair [x, y] of numbers"),
    ([(-1.0, -1.0), (3.0, -1.0), (3.0, 1.0), (-1.0, 1.0)], "in front of the camera"),
    ([(0.0, -1.0), (3.0, -1.0), (3.0, 1.0)], "in front of the camera"),
]


def _pentagram() -> list[tuple[float, float]]:
    """Five points of a regular pentagon (x > 0) visited every second one: all left turns,
    winding twice (self-intersecting)."""
    pts = [(3.0 + math.cos(2 * math.pi * k / 5), math.sin(2 * math.pi * k / 5)) for k in range(5)]
    return [pts[(2 * k) % 5] for k in range(5)]


@pytest.mark.parametrize(("vertices", "reason"), [*BAD_POLYGONS, (_pentagram(), "winds")])
def test_bad_polygons_are_refused_with_the_reason(vertices: list[object], reason: str) -> None:
    with pytest.raises(ParameterError, match="footprint") as err:
        Footprint(tuple(vertices))  # type: ignore[arg-type]
    assert reason in str(err.value)


def test_scenario_checks_the_desired_position_and_the_collision_circle() -> None:
    sc = default_scenario()  # r_d = 1.5, r_0 = 0.2
    with pytest.raises(ParameterError, match="desired position"):  # (1.5, 0) outside
        dataclasses.replace(sc, footprint=Footprint(((2.0, -1.0), (3.0, -1.0), (3.0, 1.0))))
    with pytest.raises(ParameterError, match="desired position"):  # on the near edge
        dataclasses.replace(
            sc, footprint=Footprint(((1.5, -1.0), (3.0, -1.0), (3.0, 1.0), (1.5, 1.0)))
        )
    near = Footprint(((0.3, -0.2), (3.0, -1.0), (3.0, 1.0), (0.3, 0.2)))  # min range 0.3 < 0.4
    with pytest.raises(ParameterError, match="misses"):
        dataclasses.replace(sc, footprint=near)
    assert dataclasses.replace(sc, footprint=near, include_collision=False).collision_mode == "off"
    # F a vertex but the circle reaches the line y = -0.3 too: 2 r_0 = 0.4 > 0.3.
    short = Footprint(((0.0, 0.0), (0.3, -0.3), (2.0, -0.3), (2.0, 0.3), (0.3, 0.3)))
    with pytest.raises(ParameterError, match="outside the collision circle"):
        dataclasses.replace(sc, footprint=short)
    assert dataclasses.replace(sc, footprint=example("trapezoid")).collision_mode == "inactive"
    assert dataclasses.replace(sc, footprint=example("sector_offset")).collision_mode == "apex"


def test_file_keys_are_checked() -> None:
    with pytest.raises(ParameterError, match=r"footprint\.colour"):
        footprint_from_table({"vertices": [[0, 0], [1, -1], [1, 1]], "colour": "red"})
    with pytest.raises(ParameterError, match=r"footprint\.vertices"):
        footprint_from_table({"name": "no vertices"})


def test_scenario_round_trip_keeps_the_footprint() -> None:
    sc = dataclasses.replace(default_scenario(), footprint=example("trapezoid"))
    from viscert.invariance.certificate import scenario_json

    assert Scenario.from_dict(scenario_json(sc)) == sc


# --------------------------------------------------------------------------- the triangle
TRIANGLE_CASES = [
    ("los", {}),
    ("los", {"k1": 1.0, "k2": 2.0}),  # refuted at the front corner
    ("los-measured", {}),
    ("los-measured", {"k2": 0.5}),
    ("fixed", {}),
]


@pytest.mark.parametrize(("law", "gains"), TRIANGLE_CASES)
def test_the_paper_triangle_as_a_footprint_reproduces_todays_certificate(
    law: str, gains: dict[str, float]
) -> None:
    base = default_scenario()
    g = Gains(gains.get("k1", base.gains.k1), gains.get("k2", base.gains.k2))
    paper = dataclasses.replace(base, law=FollowerLaw(LawKind(law)), gains=g)
    triangle = paper_triangle(paper.sensor.alpha, paper.sensor.L_s)
    mine = dataclasses.replace(paper, footprint=triangle)
    for method in ("interval", "sampling"):
        a, b = certify(paper, method=method), certify(mine, method=method)
        assert a.verdict is b.verdict
        np.testing.assert_allclose(b.margin, a.margin, rtol=TRIANGLE_RTOL, atol=TRIANGLE_ATOL)
        by_name = {f.name: f for f in b.faces}
        assert len(by_name) == len(a.faces)
        for face in a.faces:
            other = by_name[PAPER_TO_FOOTPRINT[face.name]]
            assert other.verdict is face.verdict, face.name
            np.testing.assert_allclose(
                other.margin, face.margin, rtol=TRIANGLE_RTOL, atol=TRIANGLE_ATOL
            )


# --------------------------------------------------------------------------- dense oracle
def _state(p: NDArray[np.float64], beta: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """F's state (x, y, beta) in L's frame with L at p (F's camera frame) and heading beta."""
    c, s = np.cos(beta), np.sin(beta)
    return -(c * p[..., 0] - s * p[..., 1]), -(s * p[..., 0] + c * p[..., 1]), beta


def _p_dot(
    x: NDArray[np.float64], y: NDArray[np.float64], b: NDArray[np.float64], rates: tuple
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """d/dt of p = (-x cos b - y sin b, x sin b - y cos b), L's position in F's frame."""
    xd, yd, bd = rates
    c, s = np.cos(b), np.sin(b)
    px = -xd * c + x * s * bd - yd * s - y * c * bd
    py = xd * s + x * c * bd - yd * c + y * s * bd
    return px, py


def dense_hdot(
    scenario: Scenario, p: NDArray[np.float64], n: NDArray[np.float64], form: str
) -> NDArray[np.float64]:
    """Worst-case hdot (over the 4 leader vertices) of the edge with outward normal ``n`` at
    L positions ``p`` (k x 2), every heading; in the unit of that edge's certificate."""
    theta = np.linspace(-np.pi, np.pi, HEADINGS)
    rho = np.hypot(p[:, 0], p[:, 1])
    phi = np.arctan2(p[:, 1], p[:, 0])
    # beta = theta + pi - phi (design notes): every heading theta of F seen from L.
    beta = (theta[None, :] + np.pi - phi[:, None] + np.pi) % (2 * np.pi) - np.pi
    pp = np.broadcast_to(p[:, None, :], (*beta.shape, 2))
    x, y, b = _state(pp, beta)
    rhs = closed_loop_rhs(scenario.law.kind)
    lb = scenario.leader
    worst = np.full(beta.shape, -np.inf)
    for u_L in lb.u_L_interval:
        for w_L in (-lb.w_LM, lb.w_LM):
            rates = rhs(x, y, b, u_L, w_L, *scenario_vector(scenario))
            px, py = _p_dot(x, y, b, rates)
            worst = np.maximum(worst, n[0] * px + n[1] * py)
    norm = float(np.hypot(*n))
    if form == "range":  # h = g / |n . u| on the face
        scale = np.abs(n[0] * np.cos(phi) + n[1] * np.sin(phi))
    elif form == "bearing":  # h = g / (rho |n|)
        scale = rho * norm
    else:
        scale = np.full_like(rho, norm)
    return worst / scale[:, None]


def _edge_points(a: NDArray[np.float64], b: NDArray[np.float64], rho_lo: float) -> NDArray:
    t = np.linspace(0.0, 1.0, EDGE_POINTS)
    pts = a[None, :] + t[:, None] * (b - a)[None, :]
    return pts[np.hypot(pts[:, 0], pts[:, 1]) >= rho_lo]


DENSE_CASES = [
    ("trapezoid", "los", 2.0, Verdict.CERTIFIED),
    ("trapezoid", "los-measured", 2.0, Verdict.CERTIFIED),
    ("sector_offset", "los", 2.0, Verdict.CERTIFIED),
    ("sector_offset", "los-measured", 2.0, Verdict.CERTIFIED),
    # k2 = 0.5 < w_LM / 20 deg: the side at -20 deg gives way (edge 0, hdot = 0.125 rad/s).
    ("sector_offset", "los", 0.5, Verdict.REFUTED),
]


@pytest.mark.parametrize(("name", "law", "k2", "verdict"), DENSE_CASES)
def test_dense_independent_hdot_against_the_certificate(
    name: str, law: str, k2: float, verdict: Verdict
) -> None:
    fp = example(name)
    base = default_scenario()
    sc = dataclasses.replace(
        base, law=FollowerLaw(LawKind(law)), gains=Gains(base.gains.k1, k2), footprint=fp
    )
    cert = certify(sc, method="interval")
    assert cert.verdict is verdict
    margins = {f.name: f.margin for f in cert.faces}
    vertices = np.array(fp.vertices)
    forms = edge_forms(fp)
    rho_lo = 2.0 * sc.formation.r_0 if sc.collision_mode == "apex" else 0.0
    dense_max = -np.inf
    for i, form in enumerate(forms):
        a, b = vertices[i], vertices[(i + 1) % len(vertices)]
        n = np.array([b[1] - a[1], a[0] - b[0]])
        values = dense_hdot(sc, _edge_points(a, b, rho_lo), n, form)
        top = float(np.max(values))
        dense_max = max(dense_max, top)
        if verdict is Verdict.CERTIFIED:
            assert top <= margins[f"edge{i}"] + DENSE_ATOL, f"edge{i}"
            assert top >= margins[f"edge{i}"] - TIGHT_ATOL, f"edge{i}: a loose certificate"
        for j in (i, (i + 1) % len(vertices)):  # the corners at both ends
            label = f"vertex{j}:edge{i}"
            if label in margins:
                corner = float(np.max(dense_hdot(sc, vertices[j][None, :], n, form)))
                assert corner <= margins[label] + DENSE_ATOL, label
    if sc.collision_mode == "apex":  # h3 = 2 r_0 - rho: hdot = -rho_dot
        e0, e1 = vertices[1], vertices[-1]
        phis = np.linspace(math.atan2(e0[1], e0[0]), math.atan2(e1[1], e1[0]), EDGE_POINTS)
        arc = 2.0 * sc.formation.r_0 * np.stack([np.cos(phis), np.sin(phis)], axis=1)
        radial = dense_hdot_radial(sc, arc)
        assert float(np.max(radial)) <= margins["collision"] + DENSE_ATOL
    if verdict is Verdict.REFUTED:
        assert dense_max > 0.0  # the oracle sees the violation too
        assert cert.counterexample is not None and cert.counterexample.hdot > 0.0
        assert cert.counterexample.face in ("edge0", "vertex1:edge0", "collision-edge0:edge0")


def dense_hdot_radial(scenario: Scenario, p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Worst-case d/dt (2 r_0 - rho) at L positions ``p``: -(p . pdot) / rho."""
    theta = np.linspace(-np.pi, np.pi, HEADINGS)
    phi = np.arctan2(p[:, 1], p[:, 0])
    beta = (theta[None, :] + np.pi - phi[:, None] + np.pi) % (2 * np.pi) - np.pi
    pp = np.broadcast_to(p[:, None, :], (*beta.shape, 2))
    x, y, b = _state(pp, beta)
    rhs = closed_loop_rhs(scenario.law.kind)
    worst = np.full(beta.shape, -np.inf)
    for u_L in scenario.leader.u_L_interval:
        for w_L in (-scenario.leader.w_LM, scenario.leader.w_LM):
            px, py = _p_dot(x, y, b, rhs(x, y, b, u_L, w_L, *scenario_vector(scenario)))
            rho = np.hypot(pp[..., 0], pp[..., 1])
            worst = np.maximum(worst, -(pp[..., 0] * px + pp[..., 1] * py) / rho)
    return worst


# --------------------------------------------------------------------------- face geometry
def _hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Counter-clockwise convex hull (monotone chain), strictly convex (collinear dropped)."""
    pts = sorted(set(points))

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    upper: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


@st.composite
def footprints(draw: st.DrawFn) -> Footprint:
    """Convex polygons in front of the camera, with F as a vertex or not (valid by
    construction; a draw the exact checks still refuse, e.g. near-collinear, is rejected)."""
    coord = st.floats(0.2, 4.0, allow_nan=False)
    side = st.floats(-3.0, 3.0, allow_nan=False)
    points = draw(st.lists(st.tuples(coord, side), min_size=3, max_size=7))
    if draw(st.booleans()):
        points.append((0.0, 0.0))
    hull = _hull(points)
    assume(len(hull) >= 3)
    try:
        return Footprint(tuple(hull))
    except ParameterError:
        assume(False)
        raise


GEOMETRY_TOL = 1e-9


@given(fp=footprints(), collision=st.booleans())
@settings(max_examples=15)
def test_faces_lie_on_the_boundary_and_cover_every_edge(fp: Footprint, collision: bool) -> None:
    """Every face point is on its edge (g = 0) and inside the others (g <= 0), and each edge
    face runs from one end of its edge to the other (the faces cover dK)."""
    from viscert.models.footprint import collision_mode
    from viscert.models.footprint_faces import footprint_faces
    from viscert.models.lie import AffineSplit
    from viscert.models.numeric import split_model

    r_0 = 0.05
    try:
        mode = collision_mode(fp, r_0, collision)
    except ParameterError:
        assume(False)
        raise
    base = default_scenario()
    sc = dataclasses.replace(
        base, formation=dataclasses.replace(base.formation, r_0=r_0), include_collision=collision
    )
    v = np.array(fp.vertices)
    normals = [np.array([float(n[0]), float(n[1])]) for n, _ in fp.edges()]
    offsets = [float(c) for _, c in fp.edges()]
    for face in footprint_faces(fp, mode):
        # Only the face's bounds and points: no Lie derivative is derived (seconds a face).
        zero = sp.Integer(0)
        model = split_model(face, AffineSplit(zero, zero, zero, zero, zero))
        bounds = model.bounds(sc)
        grid = [np.linspace(lo, hi, 5) for lo, hi in bounds]
        pts = []
        for values in np.stack(np.meshgrid(*grid, indexing="ij"), axis=-1).reshape(-1, len(grid)):
            state = model.point(values, sc)
            pts.append(
                [state["rho"] * math.cos(state["phi"]), state["rho"] * math.sin(state["phi"])]
            )
        p = np.array(pts)
        g = np.stack(
            [(p @ n - c) / np.linalg.norm(n) for n, c in zip(normals, offsets, strict=True)], axis=1
        )
        assert np.all(g <= GEOMETRY_TOL), face.name
        if face.name == "collision" or face.name.endswith(":h3"):
            np.testing.assert_allclose(np.hypot(*p.T), 2 * r_0, rtol=1e-9)
            continue
        i = int(face.name.rsplit("edge", 1)[1])
        np.testing.assert_allclose(g[:, i], 0.0, atol=GEOMETRY_TOL)
        if face.name == f"edge{i}":  # both ends of the edge (or the collision circle) reached
            ends = {tuple(np.round(q, 6)) for q in (p[0], p[-1])}
            a, b = v[i], v[(i + 1) % len(v)]
            targets = {tuple(np.round(q, 6)) for q in (a, b) if q.any() or mode != "apex"}
            assert len(targets & ends) == len(targets), (face.name, ends, targets)
