"""``certify`` + the falsifier: a leader trajectory from a touch point, never a refutation."""

from __future__ import annotations

import hashlib
import json
import math

import pytest
from test_reach_family import formation_k15
from test_reach_kernel import _independent_max_h
from test_refutation import ALPHA, side_scenario
from viscert.cli.main import main
from viscert.invariance.certificate import Certificate, FaceResult, Verdict
from viscert.invariance.certify import certify
from viscert.invariance.refutation import PointProof, touch_reason
from viscert.models.numeric import constraint_values, scenario_vector
from viscert.reachability import strengthen
from viscert.reachability.replay import EXIT_MARGIN, LeaderSignal
from viscert.reachability.strengthen import touch_points, trajectory_witness

#: A short search keeps these tests at a few seconds (the CLI's default is longer).
SHORT_HORIZON = 0.3
SHORT_INTERVALS = 4


@pytest.fixture(scope="module")
def touching():
    """w_LM = alpha, k2 = 1: hdot = w_L - k2 phi = 0 exactly on the side faces (LOS law)."""
    scenario = side_scenario(ALPHA, 1.0)
    return scenario, certify(scenario, method="sampling", grid=64)


def test_touch_points_are_the_side_face_points_of_the_touch_note(touching) -> None:
    scenario, cert = touching
    points = touch_points(scenario, cert)
    assert points and {p.face for p in points} <= {"side+", "side-", "corner+collision:h1"}
    params = scenario_vector(scenario)
    for p in points:
        h1 = float(constraint_values()(*p.q, *params)[0])
        assert abs(h1) <= 1e-12  # on the side face: |phi| = alpha
        assert abs(p.v_L[1]) == scenario.leader.w_LM
    assert len({p.q for p in points}) == len(points) <= strengthen.MAX_TOUCH_POINTS


def test_a_kept_touch_gets_no_witness_and_stays_unknown(touching) -> None:
    """Oracle: phidot = -k2 phi + w_L <= 0 at phi = alpha whatever the leader does, so K is
    kept; a witness here would be a false claim of the replay."""
    scenario, cert = touching
    found = trajectory_witness(scenario, cert, horizon=SHORT_HORIZON, intervals=SHORT_INTERVALS)
    assert found is not None and found["witness"] is None
    assert all(e["constant_input"]["max_h"] <= EXIT_MARGIN for e in found["searched"])
    assert all(e["falsifier"]["max_h"] <= EXIT_MARGIN for e in found["searched"])
    assert cert.verdict is Verdict.UNKNOWN


def _front_corner_touch(scenario) -> Certificate:
    """A hand-made UNKNOWN certificate naming the k1 = 1.5 front corner as a touch point
    (there the state does leave K: the issue's violation sliver)."""
    phi, theta = scenario.sensor.alpha - 1e-6, math.pi - 0.017
    proof = PointProof((phi, theta), (1.0, -0.5), 0.0, 0.0, 64)
    note = touch_reason("front", ["phi", "theta"], proof)
    face = FaceResult("front", "h2", Verdict.UNKNOWN, 0.0, 1, note=note, touch=note)
    return Certificate(Verdict.UNKNOWN, 0.0, "sampling", "hand-made", (face,), scenario)


def test_a_touch_that_is_left_gets_a_replayed_witness_but_no_refutation() -> None:
    scenario = formation_k15()
    cert = _front_corner_touch(scenario)
    found = trajectory_witness(scenario, cert, horizon=SHORT_HORIZON, intervals=SHORT_INTERVALS)
    assert found is not None and found["witness"] is not None
    witness = found["witness"]
    assert witness["replay"]["leaves_K"] and "not a proof" in witness["proves"]
    leader = witness["leader"]
    signal = LeaderSignal(
        tuple(leader["times"]), tuple(zip(leader["u_L"], leader["w_L"], strict=True))
    )
    assert signal.admissible(scenario)
    assert _independent_max_h(scenario, tuple(witness["q0"]), signal) > EXIT_MARGIN
    assert cert.verdict is Verdict.UNKNOWN


def test_a_certificate_without_touch_is_not_searched() -> None:
    scenario = formation_k15()
    cert = _front_corner_touch(scenario)
    plain = Certificate(Verdict.UNKNOWN, 0.0, "sampling", "x", (), scenario)
    assert trajectory_witness(scenario, plain) is None
    refuted = Certificate(Verdict.REFUTED, 1.0, "sampling", "x", cert.faces, scenario)
    assert trajectory_witness(scenario, refuted) is None


def test_cli_certify_puts_the_search_beside_an_unchanged_digest(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(strengthen, "STRENGTHEN_HORIZON", SHORT_HORIZON)
    monkeypatch.setattr(strengthen, "STRENGTHEN_INTERVALS", SHORT_INTERVALS)
    argv = ["certify", "--w-lm", repr(ALPHA), "--k2", "1", "--law", "los"]
    code = main([*argv, "--method", "sampling", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 3 and out["verdict"] == "unknown"
    assert out["trajectory_witness"] is None and out["trajectory_search"]
    # The digest covers the certificate alone: the evidence lies beside it.
    beside = ("digest", "timing", "trajectory_witness", "trajectory_search")
    body = {k: v for k, v in out.items() if k not in beside}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))
    assert out["digest"] == "sha256:" + hashlib.sha256(text.encode()).hexdigest()
    code = main([*argv, "--method", "sampling"])
    assert code == 3
    assert "trajectory witness: no leader trajectory found" in capsys.readouterr().out
