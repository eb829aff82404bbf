"""Strict refutation: REFUTED only with hdot > 0 proved in arb; hdot = 0 is UNKNOWN.

The oracle is the closed form of the line-of-sight side face phi = +alpha: hdot = w_L -
k2 alpha (phidot = -k2 phi + w_L), evaluated here in exact rational arithmetic from the
binary float inputs (:class:`fractions.Fraction`), independent of sympy, the generated
programs and arb.
"""

from __future__ import annotations

import dataclasses
import json
import math
from fractions import Fraction

import numpy as np
import pytest
from paper_law import paper_scenario
from viscert.cli.main import main
from viscert.gains.tuning import prove_actuator_limits
from viscert.invariance.certificate import Verdict
from viscert.invariance.certify import certify
from viscert.invariance.margin_enclosure import face_programs
from viscert.invariance.refutation import NOT_NECESSARY, TOUCH_WIDTH, PointProof, prove_point
from viscert.invariance.sampling import model_for
from viscert.models.numeric import scenario_vector
from viscert.models.parameters import Gains, LeaderBounds, Scenario, default_scenario

ALPHA = math.radians(30.0)
#: The issue's case: k2 a hair below w_LM / alpha = 3 / pi (w_LM = 0.5, alpha = 30 deg).
ISSUE_K2 = 0.954929658551372
#: Float steps of k2 either side of w_LM / alpha in the dense sign test.
ULPS = 6
#: Side-face points (rho, theta) of the dense sign test.
SIDE_POINTS = ((0.4, -math.pi), (2.59375, -3.03), (4.0, 0.5), (1.5, math.pi))


def side_scenario(w_LM: float, k2: float, k1: float = 3.0) -> Scenario:
    """The default formation under the paper's law, leader turn bound w_LM, gains (k1, k2)."""
    base = paper_scenario()
    return dataclasses.replace(base, leader=LeaderBounds(0.5, w_LM), gains=Gains(k1, k2))


def exact_side_hdot(scenario: Scenario) -> Fraction:
    """The closed form w_LM - k2 alpha of side+ at the worst w_L, in exact rationals."""
    return Fraction(scenario.leader.w_LM) - Fraction(scenario.gains.k2) * Fraction(
        scenario.sensor.alpha
    )


def test_exactly_zero_hdot_is_unknown_not_refuted() -> None:
    """w_LM = alpha, k2 = 1 (floats): hdot = 0 exactly on the side faces, K is kept."""
    scenario = side_scenario(ALPHA, 1.0)
    assert exact_side_hdot(scenario) == 0
    for method in ("sampling", "interval", "auto"):
        cert = certify(scenario, method=method, grid=64)
        assert cert.verdict is Verdict.UNKNOWN, method
        assert cert.counterexample is None
        assert "hdot = 0 within arb precision at side" in cert.reason
        assert NOT_NECESSARY in cert.reason
        touched = {f.name for f in cert.faces if f.touch}
        assert {"side+", "side-"} <= touched, method
        assert all(f.verdict is not Verdict.REFUTED for f in cert.faces)


def test_the_issues_case_is_refuted_with_a_proved_positive_hdot() -> None:
    """k2 = 0.954929658551372 < w_LM / alpha: hdot = +5.3e-17 for the exact inputs."""
    scenario = side_scenario(0.5, ISSUE_K2)
    exact = exact_side_hdot(scenario)
    assert exact > 0
    for method in ("sampling", "interval"):
        cert = certify(scenario, method=method, grid=64)
        assert cert.verdict is Verdict.REFUTED, method
        cex = cert.counterexample
        assert cex is not None and cex.constraint == "h1"
        assert cex.hdot_lower is not None and cex.hdot_upper is not None
        assert 0.0 < cex.hdot_lower <= exact <= cex.hdot_upper
        body = cex.to_json()
        assert {"face", "constraint", "q", "v_L", "hdot", "simulation"} <= set(body)
        assert body["hdot_lower"] == cex.hdot_lower and body["face_point"]
        assert "arb" in body["proof"]


@pytest.mark.parametrize("w_LM", [0.5, 0.3, ALPHA])
def test_point_proof_sign_matches_the_exact_closed_form(w_LM: float) -> None:
    """Around k2 = w_LM / alpha, ULPS float steps each way: the arb sign is the exact one."""
    k2_mid = w_LM / ALPHA
    k2s = [k2_mid]
    for direction in (-math.inf, math.inf):
        k2 = k2_mid
        for _ in range(ULPS):
            k2 = math.nextafter(k2, direction)
            k2s.append(k2)
    model = model_for(side_scenario(w_LM, k2_mid), "side+")
    programs = face_programs(model.split, model.free, False)
    signs = set()
    for k2 in k2s:
        scenario = side_scenario(w_LM, k2)
        exact = exact_side_hdot(scenario)
        signs.add(np.sign(float(exact)) if exact else 0)
        for point in SIDE_POINTS:
            proof = prove_point(
                programs, point, scenario_vector(scenario), 3.0, k2, scenario.leader
            )
            assert proof.refutes == (exact > 0), (k2, point)
            assert proof.touches == (exact == 0), (k2, point)
            assert proof.upper - proof.lower <= TOUCH_WIDTH
            assert (proof.upper < 0.0) == (exact < 0), (k2, point)
            assert proof.lower <= exact <= proof.upper
    assert {-1, 1} <= signs  # both sides of the threshold were tested


def test_cli_exit_code_of_an_exactly_zero_hdot(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["certify", "--law", "los", "--w-lm", repr(ALPHA), "--k2", "1"]
    code = main([*argv, "--method", "sampling", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 3
    assert out["verdict"] == "unknown" and out["counterexample"] is None
    assert "hdot = 0 within arb precision" in out["reason"]


def test_an_actuator_limit_met_with_equality_is_not_refuted() -> None:
    """max over K of u_F = k1 (L_s - r_d) + u_LM = 5.5 exactly (at the far corner of K):
    u_FM = 5.5 is met with equality (UNKNOWN, touching), just below it is REFUTED with a
    proved positive excess, just above it is CERTIFIED."""
    scenario = dataclasses.replace(default_scenario(), gains=Gains(2.0, 1.0))
    peak = 2.0 * (4.0 - 1.5) + 0.5
    assert peak == 5.5

    def plus_u_F(limit: float):
        return prove_actuator_limits(scenario, limit, None)[0]

    equal = plus_u_F(peak)
    assert equal.verdict is Verdict.UNKNOWN
    assert "met with equality" in equal.touch and "u_F" in equal.touch
    below = plus_u_F(math.nextafter(peak, 0.0))
    assert below.verdict is Verdict.REFUTED
    cex = below.counterexample
    assert cex is not None and cex.hdot_lower is not None and cex.hdot_lower > 0.0
    assert plus_u_F(peak * (1 + 1e-9)).verdict is Verdict.CERTIFIED


def test_a_non_finite_or_wide_ball_is_undecided_not_a_touch() -> None:
    """A singular point (infinite ball) or a wide ball says nothing about hdot = 0."""
    for lower, upper in ((-math.inf, math.inf), (-1e-3, 1e-3), (math.nan, math.nan)):
        proof = PointProof((0.0, 0.0), (0.5, 0.3), lower, upper, 256)
        assert not proof.refutes and not proof.touches
    assert PointProof((0.0,), (0.5, 0.3), 0.0, 0.0, 64).touches
    assert PointProof((0.0,), (0.5, 0.3), 1e-300, 2e-300, 64).refutes
