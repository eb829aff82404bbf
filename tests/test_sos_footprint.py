"""The SOS method on convex footprints (issue 14): polynomial faces from the footprint's
symbolic model, checked against a dense independent evaluation, the triangle as a
footprint, refusals, and certificate files that carry the footprint."""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import pytest
from test_footprint import (
    DENSE_ATOL,
    EDGE_POINTS,
    TIGHT_ATOL,
    _edge_points,
    dense_hdot,
    dense_hdot_radial,
    example,
)
from viscert.cli import check_sos
from viscert.cli.main import main
from viscert.invariance.certificate import Certificate, Verdict
from viscert.invariance.certify import certify
from viscert.invariance.sos import sos_search
from viscert.invariance.sos.certificate_file import dumps, verify_text
from viscert.models.errors import ParameterError
from viscert.models.footprint import Footprint, paper_triangle
from viscert.models.footprint_faces import edge_forms
from viscert.models.parameters import FollowerLaw, Gains, LawKind, Scenario, default_scenario

#: Two SDPs on the same polynomials up to a few ulps of their coefficients (the triangle's
#: vertices are rounded floats) stop at slightly different interior points: their checked
#: margins agree to the solver's accuracy, not to the ulp.
SOS_TRIANGLE_ATOL = 1e-6
#: Without the collision face, dense edge points nearer F than this are skipped (F itself,
#: where the laws are singular; the next dense point is ~1 cm away) [m].
OFF_F_M = 1e-9


def scenario(law: str, k1: float | None = None, k2: float | None = None, **kw: object) -> Scenario:
    base = default_scenario()
    gains = Gains(k1 or base.gains.k1, k2 or base.gains.k2)
    return dataclasses.replace(base, law=FollowerLaw(LawKind(law)), gains=gains, **kw)  # type: ignore[arg-type]


def face_margin(cert: Certificate, name: str) -> float:
    """The proved margin of a face, the worst of its pieces (edge0[rho<=r_d], ...)."""
    values = [f.margin for f in cert.faces if f.name == name or f.name.startswith(f"{name}[")]
    assert values, name
    return max(values)


def dense_maximum(sc: Scenario, cert: Certificate | None) -> float:
    """The dense independent worst hdot over every edge, corner and the collision arc; each
    below the SOS margin of its face when ``cert`` is given."""
    fp = sc.footprint
    assert fp is not None
    vertices = np.array(fp.vertices)
    # Without the collision face the edges from F reach rho = 0, outside the state space
    # (the laws are singular at F): every other point of the edge is evaluated.
    rho_lo = 2.0 * sc.formation.r_0 if sc.collision_mode == "apex" else OFF_F_M
    top = -np.inf
    for i, form in enumerate(edge_forms(fp)):
        a, b = vertices[i], vertices[(i + 1) % len(vertices)]
        n = np.array([b[1] - a[1], a[0] - b[0]])
        edge = float(np.max(dense_hdot(sc, _edge_points(a, b, rho_lo), n, form)))
        top = max(top, edge)
        if cert is not None:
            assert edge <= face_margin(cert, f"edge{i}") + DENSE_ATOL, f"edge{i}"
        for j in (i, (i + 1) % len(vertices)):
            label = f"vertex{j}:edge{i}"
            if cert is not None and any(f.name == label for f in cert.faces):
                corner = float(np.max(dense_hdot(sc, vertices[j][None, :], n, form)))
                assert corner <= face_margin(cert, label) + DENSE_ATOL, label
    if sc.collision_mode == "apex":
        e0, e1 = vertices[1], vertices[-1]
        phis = np.linspace(np.arctan2(e0[1], e0[0]), np.arctan2(e1[1], e1[0]), EDGE_POINTS)
        arc = 2.0 * sc.formation.r_0 * np.stack([np.cos(phis), np.sin(phis)], axis=1)
        radial = float(np.max(dense_hdot_radial(sc, arc)))
        top = max(top, radial)
        if cert is not None:
            assert radial <= face_margin(cert, "collision") + DENSE_ATOL
    return top


CERTIFIED_CASES = [
    ("los", None, None),
    ("los", 3.0, 0.8),  # a small margin (-0.07)
    ("los-measured", None, None),
    ("los-measured", 1.0, 2.0),
]


@pytest.mark.parametrize(("law", "k1", "k2"), CERTIFIED_CASES)
def test_a_certified_trapezoid_bounds_the_dense_independent_hdot(
    law: str, k1: float | None, k2: float | None
) -> None:
    sc = scenario(law, k1, k2, footprint=example("trapezoid"))
    cert = certify(sc, method="sos")
    assert cert.verdict is Verdict.CERTIFIED, cert.reason
    assert cert.method == "sos" and cert.margin < 0.0
    top = dense_maximum(sc, cert)  # every face's dense maximum below its proved margin
    assert top <= cert.margin + DENSE_ATOL
    # Not tight in general: delta bounds c^m t^n hdot (weight <= 1) by a degree-4 certificate;
    # at the default gains of "los" the bound is within the interval method's tightness.
    if (law, k1, k2) == ("los", None, None):
        assert top >= cert.margin - TIGHT_ATOL, "a loose certificate"


REFUTED_CASES = [
    ("los", 1.0, 2.0),
    ("los", 0.5, 0.5),
    ("los-measured", 0.5, 0.5),
    ("los-measured", 3.0, 0.8),
]


@pytest.mark.parametrize(("law", "k1", "k2"), REFUTED_CASES)
def test_a_refuted_trapezoid_is_not_certified(law: str, k1: float, k2: float) -> None:
    sc = scenario(law, k1, k2, footprint=example("trapezoid"))
    assert dense_maximum(sc, None) > 0.0  # the independent oracle sees hdot > 0 on dK
    assert certify(sc, method="interval").verdict is Verdict.REFUTED
    cert = certify(sc, method="sos")
    assert cert.verdict is Verdict.UNKNOWN  # SOS never refutes, and must not certify
    assert cert.margin == np.inf


#: Asymmetric footprints: the constant-x edge's arc is not centred on phi = 0 (the method
#: proves it on |phi| <= the widest bearing, a superset); with F, without it, and without
#: the collision face (the edges from F down to rho = 0).
ASYMMETRIC = [
    (((0.0, 0.0), (3.0, -0.75), (3.0, 2.25)), True),
    (((0.75, -0.1875), (2.5, -0.625), (2.5, 1.875), (0.75, 0.5625)), True),
    (((0.0, 0.0), (2.5, -1.25), (2.5, 0.625)), False),
]
ASYMMETRIC_CASES = [
    (0, "los", Verdict.UNKNOWN),  # refuted: w_LM beats k2 |phi| on the narrow side
    (0, "los-measured", Verdict.CERTIFIED),
    (1, "los", Verdict.UNKNOWN),
    (1, "los-measured", Verdict.CERTIFIED),
    (2, "los", Verdict.CERTIFIED),
    (2, "los-measured", Verdict.CERTIFIED),
]


@pytest.mark.parametrize(("index", "law", "verdict"), ASYMMETRIC_CASES)
def test_asymmetric_footprints_against_the_dense_oracle_and_the_interval_method(
    index: int, law: str, verdict: Verdict
) -> None:
    vertices, collision = ASYMMETRIC[index]
    sc = scenario(law, footprint=Footprint(vertices), include_collision=collision)
    cert = certify(sc, method="sos")
    assert cert.verdict is verdict, cert.reason
    if verdict is Verdict.CERTIFIED:
        assert dense_maximum(sc, cert) <= cert.margin + DENSE_ATOL
    else:  # never certified where the interval method and the dense oracle refute
        assert certify(sc, method="interval").verdict is Verdict.REFUTED
        assert dense_maximum(sc, None) > 0.0


TRIANGLE_CASES = [
    ("los", None, None, True),
    ("los", 1.0, 2.0, True),  # refuted at the front corner: SOS unknown for both
    ("los-measured", None, None, True),
    ("los-measured", None, 0.5, True),
    ("los-measured", None, None, False),  # without collision: the sides reach rho = 0
]


@pytest.mark.parametrize(("law", "k1", "k2", "collision"), TRIANGLE_CASES)
def test_the_triangle_as_a_footprint_gives_the_paper_s_sos_verdict(
    law: str, k1: float | None, k2: float | None, collision: bool
) -> None:
    paper = scenario(law, k1, k2, include_collision=collision)
    mine = dataclasses.replace(
        paper, footprint=paper_triangle(paper.sensor.alpha, paper.sensor.L_s)
    )
    a, b = certify(paper, method="sos"), certify(mine, method="sos")
    assert a.verdict is b.verdict
    if a.verdict is Verdict.CERTIFIED:
        np.testing.assert_allclose(b.margin, a.margin, rtol=0.0, atol=SOS_TRIANGLE_ATOL)
        assert dense_maximum(mine, b) <= b.margin + DENSE_ATOL


def test_the_fixed_law_is_refused_with_a_footprint_too() -> None:
    sc = scenario("fixed", footprint=example("trapezoid"))
    with pytest.raises(ParameterError, match="law"):
        certify(sc, method="sos")


def test_cli_certifies_the_offset_sector_with_sos_and_writes_a_file(tmp_path, capsys) -> None:
    """The sector's arc chords are slanted range edges (refused with exit 2 before their
    own frame, tests/test_sos_edge_frame.py): certified now, and check-sos re-derives them."""
    path = example_path("sector_offset")
    out = tmp_path / "cert.json"
    code = main(["certify", "--method", "sos", "--footprint", path, "--sos-file", str(out)])
    assert code == 0
    assert "certified" in capsys.readouterr().out
    assert main(["check-sos", str(out)]) == 0


def example_path(name: str) -> str:
    from importlib import resources

    return str(resources.files("viscert.models").joinpath(f"data/footprint_{name}.toml"))


def test_certificate_file_carries_the_footprint_and_check_sos_rederives_it(tmp_path) -> None:
    sc = scenario("los-measured", footprint=example("trapezoid"))
    run = sos_search(sc)
    assert run.verified
    text = dumps(sc, run.degree, run.certificates)
    data = json.loads(text)
    assert data["scenario"]["footprint"] == [list(v) for v in sc.footprint.vertices]  # type: ignore[union-attr]
    path = tmp_path / "cert.json"
    path.write_text(text)
    assert check_sos.run(argparse.Namespace(file=str(path))) == 0
    tampered = [
        [[0.5, -0.25], [3.2, -1.6], [3.2, 1.6], [0.5, 0.25]],  # a longer footprint
        [[0.6, -0.3], [3.0, -1.5], [3.0, 1.5], [0.6, 0.3]],  # a farther minimum range
    ]
    for vertices in tampered:
        data["scenario"]["footprint"] = vertices
        ok, messages = verify_text(json.dumps(data))
        assert not ok, vertices
        assert messages
    data["scenario"]["footprint"] = [list(v) for v in example("sector_offset").vertices]
    path.write_text(json.dumps(data))
    assert check_sos.run(argparse.Namespace(file=str(path))) == 1  # the sector's faces
    del data["scenario"]["footprint"]  # the paper's triangle: other faces entirely
    path.write_text(json.dumps(data))
    assert check_sos.run(argparse.Namespace(file=str(path))) == 1


def test_cli_certify_sos_footprint_writes_a_file_check_sos_verifies(tmp_path, capsys) -> None:
    out = tmp_path / "trap.json"
    argv = ["certify", "--method", "sos", "--footprint", example_path("trapezoid")]
    assert main([*argv, "--sos-file", str(out), "--json"]) == 0
    cert = json.loads(capsys.readouterr().out)
    assert cert["verdict"] == "certified" and cert["method"] == "sos"
    assert cert["inputs"]["footprint"] == [[0.5, -0.25], [3.0, -1.5], [3.0, 1.5], [0.5, 0.25]]
    assert main(["check-sos", str(out)]) == 0
    assert "verified" in capsys.readouterr().out
