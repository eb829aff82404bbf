"""SOS on slanted and distance footprint edges (issue 14): each such edge polynomialised in
its own frame (:mod:`viscert.invariance.sos.edge_frame`), checked against a dense
evaluation of the symbolic parts (the enclosures), the dense independent hdot of
tests/test_footprint.py (the proved margins, face by face and piece by piece), the interval
method (refuted scenarios stay unknown) and the exact re-check of certificate files
(tampered footprints fail)."""

from __future__ import annotations

import argparse
import json
import math
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from numpy.typing import NDArray
from test_footprint import DENSE_ATOL, _edge_points, dense_hdot, example
from test_sos_footprint import OFF_F_M, dense_maximum, example_path, scenario
from viscert.cli import check_sos
from viscert.cli.main import main
from viscert.invariance.certificate import Verdict
from viscert.invariance.certify import certify
from viscert.invariance.sos import sos_search
from viscert.invariance.sos.certificate_file import dumps, verify_text
from viscert.invariance.sos.faces import symbolic_faces
from viscert.invariance.sos.polynomial import FacePolynomials, Poly, face_polynomials
from viscert.models import symbols as s
from viscert.models.footprint import Footprint
from viscert.models.footprint_faces import edge_forms

#: The edges polynomialised in their own frame: the sector's four arc chords (slanted range
#: edges), the hood's two near edges and the rectangle's long sides (distance edges, the
#: rectangle's crossing rho = r_d), and edges at a constant x narrower than the footprint's
#: widest bearing (the hood's near edge, the rectangle's front). The others keep the paper's
#: forms.
FRAMED = {"sector_offset": {1, 2, 3, 4}, "hood": {0, 4, 5}, "rectangle": {0, 1, 2}}
#: A rectangle 1 m wide from 0.5 m to 3 m, corners at +-45 deg (not shipped).
RECTANGLE = Footprint(((0.5, -0.5), (3.0, -0.5), (3.0, 0.5), (0.5, 0.5)))


#: Every (footprint, law) pair of the tests.
POLYNOMIAL_CASES = [(name, law) for name in sorted(FRAMED) for law in ("los", "los-measured")]


def footprint(name: str) -> Footprint:
    return RECTANGLE if name == "rectangle" else example(name)


#: Dense points along an edge (bearings) and headings theta per point.
PHI_POINTS = 241
THETA_POINTS = 91
#: Float slack of a dense evaluation against exact rational polynomials (rounding only).
FLOAT_ATOL = 1e-9


def _evaluate(poly: Poly, x: tuple[NDArray[np.float64], ...]) -> NDArray[np.float64]:
    total = np.zeros(np.broadcast(*x).shape)
    for m, v in poly.items():
        term = np.full(total.shape, float(v))
        for xi, e in zip(x, m, strict=True):
            if e:
                term = term * xi**e
        total = total + term
    return total


@pytest.mark.parametrize("name", sorted(FRAMED))
def test_the_framed_edges_are_the_slanted_and_distance_ones(name: str) -> None:
    sc = scenario("los-measured", footprint=footprint(name))
    framed = {fp.face.split("[")[0] for fp in face_polynomials(sc) if fp.rotation is not None}
    assert framed == {f"edge{i}" for i in FRAMED[name]}


@pytest.mark.parametrize(("name", "law"), POLYNOMIAL_CASES)
def test_the_edge_polynomials_enclose_the_weighted_parts_densely(name: str, law: str) -> None:
    """On every framed edge, at dense (phi, theta): the point satisfies the face's
    constraints, 0 < W <= 1, and W part lies in [lower - error, upper + error] for each
    affine part of hdot (the parts evaluated from the symbolic model in floats, signs
    included)."""
    sc = scenario(law, footprint=footprint(name))
    symbolic = {face.name: (face, parts) for face, parts in symbolic_faces(sc)}
    values = sc.symbol_values()
    consts = [values[str(sym)] for sym in s.SCENARIO]
    framed = [fp for fp in face_polynomials(sc) if fp.rotation is not None]
    assert framed
    for fp in framed:
        face, parts = symbolic[fp.face.split("[")[0]]
        assert fp.phi_interval is not None
        (_, lo, hi), _ = face.free
        whole = fp.phi_interval[0] <= float(lo) + FLOAT_ATOL  # outward-rounded rationals
        whole = whole and fp.phi_interval[1] >= float(hi) - FLOAT_ATOL
        assert whole or fp.forced  # a whole edge covers its bearings; pieces: the test below
        parts = tuple(p.subs(dict(fp.forced)) for p in parts)  # a piece's fixed sign
        start, stop = (float(v) for v in fp.phi_interval)
        phi = np.linspace(start, stop, PHI_POINTS)[:, None]
        theta = np.linspace(-np.pi, np.pi, THETA_POINTS)[None, :]
        phi, theta = np.broadcast_arrays(phi, theta)
        assert fp.rotation is not None and fp.weight is not None
        phi_r = math.atan2(float(fp.rotation[1]), float(fp.rotation[0]))
        x = (np.cos(phi - phi_r), np.sin(phi - phi_r), np.cos(theta), np.sin(theta))
        for _, g in fp.inequalities:
            assert np.all(_evaluate(g, x) >= -FLOAT_ATOL), fp.face
        for _, e in fp.equalities:
            np.testing.assert_allclose(_evaluate(e, x), 0.0, atol=FLOAT_ATOL)
        weight = _evaluate(fp.weight, x)
        assert np.all(weight > 0.0) and np.all(weight <= 1.0 + FLOAT_ATOL), fp.face
        for part_name, part in zip(("c0", "c1", "c2", "b_u", "b_w"), parts, strict=True):
            f = sp.lambdify([s.phi, s.theta, *s.SCENARIO], part, "numpy")
            true = weight * np.broadcast_to(f(phi, theta, *consts), phi.shape)
            bounds = fp.parts[part_name]
            err = float(bounds.error) + FLOAT_ATOL
            assert np.all(true >= _evaluate(bounds.lower, x) - err), (fp.face, part_name)
            assert np.all(true <= _evaluate(bounds.upper, x) + err), (fp.face, part_name)


def _frame_degree(fp: FacePolynomials) -> int:
    return max(sum(m) for pp in fp.parts.values() for m in pp.upper)


CERTIFIED_CASES = [
    ("sector_offset", "los", None),
    ("sector_offset", "los-measured", None),
    ("hood", "los", None),
    ("hood", "los-measured", None),
    ("rectangle", "los-measured", None),  # no sign of the law on its sides
    ("rectangle", "los", 4.0),  # its sides split where they cross rho = r_d (margin -0.015)
]


@pytest.mark.parametrize(("name", "law", "k2"), CERTIFIED_CASES)
def test_sos_certifies_where_interval_does_and_bounds_the_dense_hdot(
    name: str, law: str, k2: float | None
) -> None:
    sc = scenario(law, None, k2, footprint=footprint(name))
    interval = certify(sc, method="interval")
    assert interval.verdict is Verdict.CERTIFIED and interval.margin < 0.0
    cert = certify(sc, method="sos")
    assert cert.verdict is Verdict.CERTIFIED, cert.reason
    assert cert.margin < 0.0
    framed = {f"edge{i}" for i in FRAMED[name]}
    certified = {f.name.split("[")[0] for f in cert.faces if f.verdict is Verdict.CERTIFIED}
    assert framed <= certified
    # Every face's dense independent maximum below its proved SOS margin (dense_maximum
    # asserts it face by face), and the whole footprint's below the certificate's.
    assert dense_maximum(sc, cert) <= cert.margin + 1e-9


REFUTED_CASES = [
    ("sector_offset", "los", 0.2),  # the chords give way (edges 1, 3, 4; hdot up to 0.13)
    ("hood", "los-measured", 0.2),  # the hood's distance edges (hdot 0.003 m/s) and the front
    ("rectangle", "los", 2.0),  # its split sides (hdot 0.18 m/s)
]


@pytest.mark.parametrize(("name", "law", "k1"), REFUTED_CASES)
def test_a_scenario_the_interval_method_refutes_is_never_certified(
    name: str, law: str, k1: float
) -> None:
    sc = scenario(law, k1, 2.0, footprint=footprint(name))
    assert dense_maximum(sc, None) > 0.0  # the independent oracle sees hdot > 0 on dK
    interval = certify(sc, method="interval")
    assert interval.verdict is Verdict.REFUTED
    refuted = {f.name for f in interval.faces if f.verdict is Verdict.REFUTED}
    assert refuted & {f"edge{i}" for i in FRAMED[name]}  # a framed edge itself gives way
    cert = certify(sc, method="sos")
    assert cert.verdict is Verdict.UNKNOWN and cert.margin == np.inf
    for face in refuted:  # no piece of a refuted face may be missing or all certified
        mine = [f for f in cert.faces if f.name == face or f.name.startswith(f"{face}[")]
        assert mine and not all(f.verdict is Verdict.CERTIFIED for f in mine), face


#: A hexagon around r_d (not shipped, from a seeded random audit) whose near edge 3 gives way
#: under los (interval: refuted, hdot 0.67 m/s near its vertex 3) while SOS certifies the
#: other edges' pieces and edge 3's piece beyond rho = r_d: certified pieces beside a refuted
#: one, which the face-wise dense check (the worst piece's margin) does not see.
HEXAGON = Footprint(
    (
        (2.608325, 0.067629),
        (2.164619, 0.791065),
        (1.006553, 0.821999),
        (0.265155, -0.548652),
        (1.595233, -0.809513),
        (2.670631, -0.598746),
    )
)


def _on_piece(face: FacePolynomials, points: NDArray[np.float64], r_d: float) -> NDArray:
    """Which of L's positions (k x 2) the piece ``face`` proves: within its bearings, on the
    side of rho = r_d where its forced sign of r_d - rho holds (the overlap past the root is
    its neighbour's)."""
    phi = np.arctan2(points[:, 1], points[:, 0])
    rho = np.hypot(points[:, 0], points[:, 1])
    keep = np.ones(len(points), dtype=bool)
    if face.phi_interval is not None:
        lo, hi = (float(v) for v in face.phi_interval)
        keep &= (phi >= lo) & (phi <= hi)
    for _, sign in face.forced:
        keep &= rho <= r_d if sign > 0 else rho >= r_d
    return keep


def test_each_certified_piece_bounds_the_dense_hdot_on_its_own_bearings() -> None:
    """Piece by piece on the hexagon (los, k = (2.7, 2.4)): the dense independent hdot at the
    edge's points that the piece proves (:func:`_on_piece`) stays below that piece's margin,
    and the interval method's counterexample lies on no certified piece."""
    sc = scenario("los", 2.7, 2.4, footprint=HEXAGON)
    interval = certify(sc, method="interval")
    assert interval.verdict is Verdict.REFUTED
    cert = certify(sc, method="sos")
    assert cert.verdict is Verdict.UNKNOWN
    pieces = {fp.face: fp for fp in face_polynomials(sc)}
    refuted = {f.name: f.counterexample for f in interval.faces if f.verdict is Verdict.REFUTED}
    vertices, forms, r_d = np.array(HEXAGON.vertices), edge_forms(HEXAGON), sc.formation.r_d
    checked = 0
    for face in cert.faces:
        if face.verdict is not Verdict.CERTIFIED or not face.name.startswith("edge"):
            continue
        name = face.name.split("[")[0]
        i = int(name.removeprefix("edge"))
        a, b = vertices[i], vertices[(i + 1) % len(vertices)]
        points = _edge_points(a, b, OFF_F_M)
        points = points[_on_piece(pieces[face.name], points, r_d)]
        n = np.array([b[1] - a[1], a[0] - b[0]])
        assert float(np.max(dense_hdot(sc, points, n, forms[i]))) <= face.margin + DENSE_ATOL
        checked += 1
        cex = refuted.get(name)
        if cex is not None:  # L's position in F's camera frame at the counterexample
            x, y, beta = cex.q
            p = (-x * math.cos(beta) - y * math.sin(beta), x * math.sin(beta) - y * math.cos(beta))
            assert not _on_piece(pieces[face.name], np.array([p]), r_d)[0], face.name
    assert checked >= 6 and "edge3" in refuted
    assert any(f.name.startswith("edge3[") and f.verdict is Verdict.CERTIFIED for f in cert.faces)


def test_a_framed_edge_is_split_where_the_law_s_sign_changes() -> None:
    """los: sgn(r_d - rho) in u_F changes where the rectangle's sides cross rho = r_d. Each
    side is cut into two pieces with the sign fixed, covering its bearings and overlapping
    around the root (edge_frame._close_roots), the root rho = r_d inside both."""
    sc = scenario("los", None, 4.0, footprint=RECTANGLE)
    for side, y in (("edge0", -0.5), ("edge2", 0.5)):
        pieces = [fp for fp in face_polynomials(sc) if fp.face.startswith(f"{side}[")]
        assert len(pieces) == 2
        (a0, b0), (a1, b1) = (fp.phi_interval for fp in pieces)  # type: ignore[misc]
        lo, hi = sorted((math.atan2(y, 0.5), math.atan2(y, 3.0)))
        # covering (up to the float of the bearings), overlapping
        assert a0 <= lo + FLOAT_ATOL and b1 >= hi - FLOAT_ATOL and a1 < b0
        root = math.asin(y / sc.formation.r_d)  # rho = r_d on the line y = +-0.5
        assert a1 <= root <= b0
        assert {v for fp in pieces for _, v in fp.forced} == {1, -1}


def test_the_sos_degree_is_the_front_face_s() -> None:
    """The weight (n . u / N)^m keeps every framed edge within degree 4, like c^m on the
    front face: no higher SOS degree is needed for the new edges."""
    for name, law in POLYNOMIAL_CASES:
        sc = scenario(law, footprint=footprint(name))
        for fp in face_polynomials(sc):
            if fp.rotation is not None:
                assert _frame_degree(fp) <= 4, fp.face


def test_certificate_file_of_the_sector_is_rechecked_and_a_tampered_footprint_fails(
    tmp_path,
) -> None:
    sc = scenario("los-measured", footprint=example("sector_offset"))
    run = sos_search(sc)
    assert run.verified
    text = dumps(sc, run.degree, run.certificates)
    path = tmp_path / "sector.json"
    path.write_text(text)
    assert check_sos.run(argparse.Namespace(file=str(path))) == 0
    data = json.loads(text)
    vertices = [list(v) for v in sc.footprint.vertices]  # type: ignore[union-attr]
    moved = [list(v) for v in vertices]
    moved[3] = [moved[3][0] * 1.01, moved[3][1] * 1.01]  # one chord vertex 1 % farther
    turned = [
        [x * math.cos(0.01) - y * math.sin(0.01), x * math.sin(0.01) + y * math.cos(0.01)]
        for x, y in vertices
    ]  # the mount turned by 0.01 rad: every chord's frame moves
    for tampered in (moved, turned):
        Footprint(tuple((x, y) for x, y in tampered))  # still a valid footprint
        data["scenario"]["footprint"] = tampered
        ok, messages = verify_text(json.dumps(data))
        assert not ok, tampered
        assert messages
    data["scenario"]["footprint"] = [list(v) for v in example("hood").vertices]
    ok, _ = verify_text(json.dumps(data))
    assert not ok  # another footprint's faces entirely


def test_cli_certify_sos_on_the_hood_writes_a_file_check_sos_verifies(tmp_path, capsys) -> None:
    out = tmp_path / "hood.json"
    argv = ["certify", "--method", "sos", "--footprint", example_path("hood")]
    assert main([*argv, "--sos-file", str(out), "--json"]) == 0
    cert = json.loads(capsys.readouterr().out)
    assert cert["verdict"] == "certified" and cert["method"] == "sos"
    assert main(["check-sos", str(out)]) == 0
    assert "verified" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["degree"] == 4
    # A certificate's stored rationals are what the check re-derives: one changed target
    # coefficient of a distance edge's condition fails it.
    entry = next(c for c in data["conditions"] if c["face"] == "edge0")
    first = entry["target"][0]
    first[1] = str(Fraction(first[1]) + Fraction(1, 2**40))
    out.write_text(json.dumps(data))
    assert main(["check-sos", str(out)]) == 1


def test_the_frame_is_exact_and_turned_to_the_edge() -> None:
    """(cos phi_r, sin phi_r) is an exact rational point of the unit circle within a few
    milliradians of the middle of the edge's bearings."""
    sc = scenario("los", footprint=example("sector_offset"))
    symbolic = {face.name: face for face, _ in symbolic_faces(sc)}
    for fp in face_polynomials(sc):
        if fp.rotation is None:
            continue
        cr, sr = fp.rotation
        assert cr * cr + sr * sr == 1
        (_, lo, hi), _ = symbolic[fp.face].free
        middle = (float(lo) + float(hi)) / 2.0
        assert abs(math.atan2(float(sr), float(cr)) - middle) < 1e-3
