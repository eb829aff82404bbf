"""SOS certificates: enclosures, the generated polynomials, known answers, exactness, files.

For the paper's law (the closed forms are its): :func:`paper_law.paper_scenario`; the law the
robot runs, los-measured, is tests/test_sos_measured.py's."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paper_law import PAPER_FLAGS, paper_scenario
from test_gains import least_k1_closed_form
from viscert.cli import check_sos
from viscert.invariance.certificate import Verdict
from viscert.invariance.sampling import falsify
from viscert.invariance.sos import certify_sos, largest_margin_sos, least_k1_sos, sos_search
from viscert.invariance.sos.certificate_file import dumps, verify_text
from viscert.invariance.sos.exact import ARITHMETIC, check
from viscert.invariance.sos.polynomial import enclosure_bounds, face_polynomials, phi_s_enclosure
from viscert.models.errors import ParameterError
from viscert.models.numeric import face_models, scenario_vector
from viscert.models.parameters import (
    FollowerLaw,
    Gains,
    LawKind,
    LeaderBounds,
    Scenario,
)

#: Issue 5: the SOS least k1 is within this of the closed form at degree 4.
CLOSED_FORM_RTOL = 2e-2
#: What degree 4 reaches in practice on the default scenario (GRAM_FLOOR, regulariser).
DEGREE4_RTOL = 1e-5
#: The closed form is itself a numerical maximisation: allow it this much excess.
ORACLE_RTOL = 1e-9
#: A perturbation no rounding can absorb.
TINY = Fraction(1, 2**60)
#: Agreement of the exact polynomial parts with the generated numpy forms.
PART_ATOL = 1e-12
K2_VALUES = (1.0, 2.0, 3.0)


def _eval(poly: dict, c: np.ndarray, s: np.ndarray, ct: np.ndarray, st_: np.ndarray) -> np.ndarray:
    out = np.zeros_like(c)
    for (a, b, e, f), v in poly.items():
        out = out + float(v) * c**a * s**b * ct**e * st_**f
    return out


@pytest.fixture(scope="module")
def run():
    return sos_search(paper_scenario(), degree=4, mode="margin")


@pytest.mark.parametrize("degree", [4, 6])
def test_phi_sin_phi_enclosure_is_sound(degree: int) -> None:
    bounds = enclosure_bounds(paper_scenario(), degree)
    lo, hi = phi_s_enclosure(bounds)
    # Dense check, in 30 digits, over the whole enlarged face |phi| <= acos(cos_lo).
    with mpmath.workdps(30):
        edge = mpmath.acos(mpmath.mpf(bounds.cos_lo.numerator) / bounds.cos_lo.denominator)
        assert edge >= mpmath.mpf(paper_scenario().sensor.alpha)
        for t in np.linspace(-1.0, 1.0, 801):
            phi = edge * mpmath.mpf(t)
            s = mpmath.sin(phi)
            val = phi * s
            low = sum(mpmath.mpf(v.numerator) / v.denominator * s ** m[1] for m, v in lo.items())
            high = sum(mpmath.mpf(v.numerator) / v.denominator * s ** m[1] for m, v in hi.items())
            assert low <= val <= high
    # Tight at the edge: the tail coefficient is the value of the remainder there.
    s_edge = math.sin(float(edge))
    gap = _eval(hi, np.zeros(1), np.array([s_edge]), np.zeros(1), np.zeros(1))[0]
    assert gap - float(edge) * s_edge < 1e-9


def test_polynomials_match_the_symbolic_model() -> None:
    """c^m part (generated from viscert.models.lie) equals / encloses the numpy form of the same
    split."""
    scenario = paper_scenario()
    rng = np.random.default_rng(5)
    faces = {fp.face: fp for fp in face_polynomials(scenario, degree=4)}
    for model in face_models(LawKind.LOS, True):
        fp = faces[model.face.name]
        bounds = model.bounds(scenario)
        coords = [rng.uniform(lo, hi, 200) for lo, hi in bounds]
        named = dict(zip((str(v) for v in model.free), coords, strict=True))
        phi = named.get("phi", np.full(200, math.copysign(scenario.sensor.alpha, 1.0)))
        if "corner-" in model.face.name or model.face.name == "side-":
            phi = -np.abs(phi)
        theta = named.get("theta", np.zeros(200))
        c, s, ct, st_ = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
        parts = model.parts(*coords, *scenario_vector(scenario))
        for name, value in zip(("c0", "c1", "c2", "b_u", "b_w"), parts, strict=True):
            value = np.broadcast_to(np.asarray(value, dtype=float), c.shape) * c**fp.power
            pp = fp.parts[name]
            err = float(pp.error) + PART_ATOL
            assert np.all(_eval(pp.lower, c, s, ct, st_) - err <= value), (model.face.name, name)
            assert np.all(value <= _eval(pp.upper, c, s, ct, st_) + err), (model.face.name, name)
            if pp.lower == pp.upper:
                np.testing.assert_allclose(_eval(pp.upper, c, s, ct, st_), value, rtol=0, atol=1e-9)


def test_default_gains_are_certified_exactly(run) -> None:
    cert = certify_sos(paper_scenario())
    assert cert.verdict is Verdict.CERTIFIED
    assert cert.method == "sos" and cert.arithmetic == ARITHMETIC
    assert run.verified and len(run.certificates) == 12 * 4
    sc = paper_scenario()
    # The side faces are exact: hdot = -k2 alpha + w_LM (minus the Gram floor).
    side = next(f for f in cert.faces if f.name == "side+")
    np.testing.assert_allclose(
        side.margin, -(sc.gains.k2 * sc.sensor.alpha - sc.leader.w_LM), rtol=0, atol=1e-5
    )


@pytest.mark.parametrize("k2", K2_VALUES)
def test_least_k1_matches_the_closed_form_at_degree_4(k2: float) -> None:
    exact = least_k1_closed_form(paper_scenario(), k2)
    found = least_k1_sos(paper_scenario(), k2, degree=4)
    assert found is not None
    assert found >= exact * (1 - ORACLE_RTOL)
    assert found <= exact * (1 + CLOSED_FORM_RTOL)
    assert found <= exact * (1 + DEGREE4_RTOL)


def test_least_k1_at_degree_6_is_not_below_the_closed_form() -> None:
    exact = least_k1_closed_form(paper_scenario(), 2.0)
    found = least_k1_sos(paper_scenario(), 2.0, degree=6)
    assert found is not None and exact * (1 - ORACLE_RTOL) <= found <= exact * (1 + DEGREE4_RTOL)


def test_no_k1_below_the_side_face_bound_on_k2() -> None:
    sc = paper_scenario()
    assert least_k1_sos(sc, 0.9 * sc.leader.w_LM / sc.sensor.alpha) is None


def test_any_perturbed_multiplier_fails_the_check(run) -> None:
    cert = next(c for c in run.certificates if c.condition.face == "front")
    assert check(cert)[0]
    n = len(cert.gram)
    for a in range(n):
        for b in range(a, n):
            gram = [list(r) for r in cert.gram]
            gram[a][b] += TINY
            if a != b:
                gram[b][a] += TINY
            bad = dataclasses.replace(cert, gram=tuple(tuple(r) for r in gram))
            assert not check(bad)[0], (a, b)
    for i, q in enumerate(cert.multiplier_grams):
        for a in range(len(q)):
            grams = [[list(r) for r in g] for g in cert.multiplier_grams]
            grams[i][a][a] += TINY
            bad = dataclasses.replace(
                cert, multiplier_grams=tuple(tuple(tuple(r) for r in g) for g in grams)
            )
            assert not check(bad)[0], (i, a)
    for j, lam in enumerate(cert.lambdas):
        for k in range(len(lam)):
            lams = [list(v) for v in cert.lambdas]
            lams[j][k] += TINY
            bad = dataclasses.replace(cert, lambdas=tuple(tuple(v) for v in lams))
            assert not check(bad)[0], (j, k)
    assert not check(dataclasses.replace(cert, delta=cert.delta + TINY))[0]
    assert not check(dataclasses.replace(cert, k1=cert.k1 - TINY))[0]


def test_an_indefinite_gram_fails_even_when_the_identity_holds(run) -> None:
    cert = next(c for c in run.certificates if c.condition.face == "corner+front:h2")
    # Move mass between sigma_0 and delta: identity kept, sigma_0 no longer PD.
    big = cert.gram[0][0] + 1
    gram = [list(r) for r in cert.gram]
    gram[0][0] -= big
    bad = dataclasses.replace(cert, gram=tuple(tuple(r) for r in gram), delta=cert.delta + big)
    ok, msg = check(bad)
    assert not ok and "positive definite" in msg


def test_certificate_file_round_trip(tmp_path, run) -> None:
    path = tmp_path / "cert.json"
    path.write_text(dumps(paper_scenario(), run.degree, run.certificates))
    assert check_sos.run(argparse.Namespace(file=str(path))) == 0
    data = json.loads(path.read_text())
    entry = data["conditions"][8]
    entry["equalities"][0]["lambda"][0] = str(Fraction(entry["equalities"][0]["lambda"][0]) + TINY)
    path.write_text(json.dumps(data))
    assert check_sos.run(argparse.Namespace(file=str(path))) == 1
    # A target that does not come from the model is rejected even with matching multipliers.
    data = json.loads(dumps(paper_scenario(), run.degree, run.certificates))
    data["scenario"]["w_LM"] = 0.25
    assert not verify_text(json.dumps(data))[0]
    path.write_text("{not json")
    assert check_sos.run(argparse.Namespace(file=str(path))) == 2


def test_forward_only_leader_uses_its_own_vertices() -> None:
    sc = paper_scenario()
    fwd = dataclasses.replace(sc, leader=LeaderBounds(sc.leader.u_LM, sc.leader.w_LM, True))
    run = sos_search(fwd, degree=4)
    assert run.verified and len(run.certificates) == 12 * 4
    assert {c.condition.vertex[0] for c in run.certificates} == {0, Fraction(sc.leader.u_LM)}


def test_uncovered_laws_raise() -> None:
    sc = dataclasses.replace(paper_scenario(), law=FollowerLaw(LawKind.FIXED))
    with pytest.raises(ParameterError, match="law"):
        certify_sos(sc)


@settings(max_examples=8)
@given(k1=st.floats(0.3, 3.0), k2=st.floats(0.4, 3.0))
def test_sos_never_certifies_refuted_gains(k1: float, k2: float) -> None:
    sc = dataclasses.replace(paper_scenario(), gains=Gains(k1, k2))
    cert = certify_sos(sc)
    assert cert.verdict is not Verdict.REFUTED
    if cert.verdict is Verdict.CERTIFIED:
        assert max(smp.margin for smp in falsify(sc, grid=41)) < 0.0


def test_touching_collision_face_is_not_certified() -> None:
    """r_d = 2 r_0: sign(r_d - 2 r_0) = 0 and hdot3 = u_L cos(theta) reaches u_LM > 0."""
    sc = paper_scenario()
    formation = dataclasses.replace(sc.formation, r_d=2 * sc.formation.r_0)
    cert = certify_sos(Scenario(formation, sc.leader, sc.gains, sc.law))
    assert cert.verdict is Verdict.UNKNOWN


def test_largest_margin_is_the_side_face_bound_at_the_box_edge() -> None:
    sc = paper_scenario()
    found = largest_margin_sos(sc, k1_max=5.0, k2_max=3.0)
    assert found is not None
    k1, k2, margin = found
    assert 0.0 < k1 <= 5.0 and 0.0 < k2 <= 3.0
    # The side faces cap every margin at -(k2 alpha - w_LM), best at k2 = k2_max.
    np.testing.assert_allclose(margin, -(3.0 * sc.sensor.alpha - sc.leader.w_LM), atol=1e-4)
    again = certify_sos(dataclasses.replace(sc, gains=Gains(k1, k2)))
    assert again.verdict is Verdict.CERTIFIED


def test_cli_certify_sos_writes_a_file_check_sos_verifies(tmp_path, capsys) -> None:
    """Through the command line: certify --method sos --sos-file, then check-sos, then tamper."""
    from viscert.cli.main import main

    path = tmp_path / "cert.json"
    paper = list(PAPER_FLAGS)  # the paper's law; los-measured: tests/test_sos_measured.py
    assert main(["certify", *paper, "--method", "sos", "--sos-file", str(path), "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["verdict"] == "certified" and first["method"] == "sos"
    assert main(["check-sos", str(path)]) == 0
    capsys.readouterr()
    # The certificate JSON is deterministic (digest and body without timing).
    assert main(["certify", *paper, "--method", "sos", "--json"]) == 0
    second = json.loads(capsys.readouterr().out)
    assert first["digest"] == second["digest"]
    data = json.loads(path.read_text())
    text = json.dumps(data).replace('"1/', '"3/', 1)
    path.write_text(text)
    assert main(["check-sos", str(path)]) != 0


def test_cli_sos_rejects_an_uncovered_law(capsys) -> None:
    from viscert.cli.main import main

    assert main(["certify", "--method", "sos", "--law", "fixed"]) == 2
    assert "law" in capsys.readouterr().err


def test_cli_region_sos_least_k1(capsys) -> None:
    from viscert.cli.main import main

    assert main(["region", "--law", "los", "--method", "sos", "--k2", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    exact = 1.4679508289  # the closed form (tests/test_gains.py derives it independently)
    assert exact <= out["k1_min"] <= exact * 1.02
