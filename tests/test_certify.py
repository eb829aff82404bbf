"""certify(): verdicts against brute force, closed forms, simulation; deterministic JSON."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import sys
import types
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from paper_law import paper_scenario
from test_sampling import los_closed_form, los_scenarios
from viscert.invariance.budget import Outcome
from viscert.invariance.certificate import Counterexample, FaceResult, Verdict
from viscert.invariance.certify import SAMPLING_ARITHMETIC, certify, field_centre_faces
from viscert.invariance.sampling import model_for
from viscert.models.errors import ParameterError
from viscert.models.numeric import face_models, scenario_vector
from viscert.models.parameters import (
    FollowerLaw,
    Gains,
    LawKind,
    Scenario,
    default_scenario,
)

#: Points per free coordinate of the test's own grid (not a multiple of the sampler's).
ORACLE_GRID = 61
#: Random boundary states drawn per face for a certified scenario.
RANDOM_STATES = 4000
#: Closed-form margins this close to 0 are left out of verdict comparisons.
DECISIVE = 1e-3
#: bound_face's margin is within about its margin_tol (1e-2) of max hdot on LOS faces.
INTERVAL_MARGIN_ATOL = 2e-2
#: The oracle's closed forms and the generated parts round differently.
ROUNDING = 1e-9
#: Relative distance from k2 = w_LM / alpha in the flip test.
FLIP = 1e-9


def brute_force_max(scenario: Scenario) -> float:
    """max over an independent grid of every face and the 4 leader vertices of hdot."""
    best = -math.inf
    params = scenario_vector(scenario)
    k1, k2, lead = scenario.gains.k1, scenario.gains.k2, scenario.leader
    for model in face_models(scenario.law.kind, scenario.include_collision):
        axes = [np.linspace(lo, hi, ORACLE_GRID) for lo, hi in model.bounds(scenario)]
        grid = np.meshgrid(*axes, indexing="ij")
        with np.errstate(all="ignore"):
            c0, c1, c2, b_u, b_w = model.parts(*grid, *params)
        for u, w in itertools.product(lead.u_L_interval, (-lead.w_LM, lead.w_LM)):
            hdot = c0 + k1 * c1 + k2 * c2 + b_u * u + b_w * w
            finite = hdot[np.isfinite(hdot)]
            if finite.size:
                best = max(best, float(finite.max()))
    return best


def interval_engine() -> types.ModuleType:
    return pytest.importorskip("viscert.invariance.branch_and_bound")


def test_bad_options_raise_parameter_error() -> None:
    scenario = default_scenario()
    kwargs: dict[str, Any]  # wrong values on purpose
    for kwargs, field in (
        ({"method": "exact"}, "method"),
        ({"grid": 1}, "grid"),
        ({"max_boxes": 0}, "max_boxes"),
    ):
        with pytest.raises(ParameterError) as err:
            certify(scenario, **kwargs)
        assert err.value.field == field


@given(los_scenarios(LawKind.LOS_MEASURED))
@settings(max_examples=15)
def test_sampling_never_certifies(scenario: Scenario) -> None:
    cert = certify(scenario, method="sampling", grid=48)
    assert cert.verdict in (Verdict.REFUTED, Verdict.UNKNOWN)
    assert cert.arithmetic == SAMPLING_ARITHMETIC
    if cert.verdict is Verdict.REFUTED:
        cex = cert.counterexample
        assert cex is not None and cex.hdot >= 0.0
        assert cex.simulation is not None
        sim = cex.simulation
        if not sim["leaves_K"]:  # it ran its horizon, or its budget ended it (and says so)
            ran = sim["outcome"] == "completed" and "touches" in sim["status"]
            assert ran or (Outcome(sim["outcome"]).cut_short and "rests on" in sim["status"])


@given(st.one_of(los_scenarios(LawKind.LOS), los_scenarios(LawKind.LOS_MEASURED)))
@settings(max_examples=15)
def test_never_certified_where_brute_force_finds_a_violation(scenario: Scenario) -> None:
    interval_engine()
    cert = certify(scenario, method="interval", max_boxes=20_000)
    if brute_force_max(scenario) > 0.0:
        assert cert.verdict is not Verdict.CERTIFIED
    if cert.verdict is Verdict.CERTIFIED:
        assert_random_boundary_states_decrease(scenario, seed=len(cert.digest()))


def assert_random_boundary_states_decrease(scenario: Scenario, seed: int) -> None:
    """hdot = c0 + k1 c1 + k2 c2 + b_u u_L + b_w w_L < 0 at random states and inputs."""
    rng = np.random.default_rng(seed)
    params = scenario_vector(scenario)
    lead = scenario.leader
    for model in face_models(scenario.law.kind, scenario.include_collision):
        lo, hi = np.array(model.bounds(scenario)).T
        free = rng.uniform(lo, hi, size=(RANDOM_STATES, lo.size))
        u_L = rng.uniform(*lead.u_L_interval, size=RANDOM_STATES)
        w_L = rng.uniform(-lead.w_LM, lead.w_LM, size=RANDOM_STATES)
        c0, c1, c2, b_u, b_w = model.parts(*free.T, *params)
        hdot = c0 + scenario.gains.k1 * c1 + scenario.gains.k2 * c2 + b_u * u_L + b_w * w_L
        assert np.all(hdot < 0.0), model.face.name


@given(los_scenarios(LawKind.LOS))
@settings(max_examples=20)
def test_los_verdict_and_margin_match_the_closed_form(scenario: Scenario) -> None:
    oracle = los_closed_form(scenario)
    assume(abs(oracle) > DECISIVE)
    sampled = certify(scenario, method="sampling", grid=64)
    assert (sampled.verdict is Verdict.REFUTED) == (oracle > 0.0)
    assert sampled.margin == pytest.approx(oracle, abs=1e-6)
    if oracle > 0.0:
        return
    interval_engine()
    cert = certify(scenario, method="interval")
    assert cert.verdict is Verdict.CERTIFIED
    assert oracle - ROUNDING <= cert.margin <= oracle + INTERVAL_MARGIN_ATOL


def flip_scenario(factor: float) -> Scenario:
    """LOS, front and collision faces safe (k1 = 3); side faces decided by k2 vs w_LM/alpha."""
    base = paper_scenario()
    k2 = base.leader.w_LM / base.sensor.alpha * factor
    return dataclasses.replace(base, gains=Gains(3.0, k2))


def test_verdict_flips_at_k2_equal_w_over_alpha() -> None:
    below = certify(flip_scenario(1.0 - FLIP))
    assert below.verdict is Verdict.REFUTED
    assert below.counterexample is not None and below.counterexample.constraint == "h1"
    assert 0.0 < below.margin < 1e-8
    assert below.counterexample.simulation is not None
    interval_engine()
    above = certify(flip_scenario(1.0 + FLIP))
    assert above.verdict is Verdict.CERTIFIED
    assert -1e-8 < above.margin < 0.0


def test_fixed_law_with_a_bearing_offset_loses_visibility() -> None:
    scenario = dataclasses.replace(
        default_scenario(), gains=Gains(3.0, 2.0), law=FollowerLaw(LawKind.FIXED, 0.35)
    )
    assert field_centre_faces(scenario) == ("side+", "side-")
    cert = certify(scenario)
    assert cert.verdict is Verdict.REFUTED
    assert "field centre" in cert.reason and "varphidot" in cert.reason
    cex = cert.counterexample
    assert cex is not None and cex.hdot > 0.0
    assert cex.simulation is not None and cex.simulation["leaves_K"] is True


def test_field_centre_on_collision_face_only_when_rd_is_2r0() -> None:
    base = dataclasses.replace(default_scenario(), law=FollowerLaw(LawKind.FIXED, 0.0))
    assert "collision" not in field_centre_faces(base)
    touching = dataclasses.replace(
        base, formation=dataclasses.replace(base.formation, r_d=2 * base.formation.r_0)
    )
    assert {"collision", "side+", "side-"} <= set(field_centre_faces(touching))
    assert field_centre_faces(default_scenario()) == ()


def without_timing(cert_json: str) -> str:
    data = json.loads(cert_json)
    data.pop("timing")
    return json.dumps(data, sort_keys=True)


@pytest.mark.parametrize("method", ["sampling", "auto"])
def test_certificate_json_is_byte_identical(method: str) -> None:
    scenario = flip_scenario(1.5)
    if method == "auto":
        interval_engine()
    first, again = certify(scenario, method=method), certify(scenario, method=method)
    assert without_timing(first.dumps()) == without_timing(again.dumps())
    assert first.digest() == again.digest()
    body = json.loads(first.dumps())
    assert body["inputs"]["k1"] == 3.0 and body["inputs"]["law"] == "los"
    assert {"verdict", "margin", "method", "arithmetic", "faces", "version"} <= set(body)


# ---------------------------------------------------------------- aggregation, engine stubbed
def fake_engine(verdicts: dict[str, Verdict]) -> types.ModuleType:
    """A stand-in for viscert.invariance.branch_and_bound whose faces get the given verdicts."""
    module = types.ModuleType("viscert.invariance.branch_and_bound")
    module.ARITHMETIC = "fake arithmetic"  # type: ignore[attr-defined]

    def bound_face(model, scenario, *, max_boxes, progress=None):  # type: ignore[no-untyped-def]
        verdict = verdicts.get(model.face.name, Verdict.CERTIFIED)
        cex = None
        if verdict is Verdict.REFUTED:
            cex = Counterexample(model.face.name, "h1", (-1.0, 0.2, 0.1), (0.5, 0.3), 0.5)
        if progress is not None:
            progress(1)
        margin = {Verdict.CERTIFIED: -1.0, Verdict.REFUTED: 0.5, Verdict.UNKNOWN: 0.25}[verdict]
        return FaceResult(model.face.name, "h1", verdict, margin, 1, counterexample=cex)

    module.bound_face = bound_face  # type: ignore[attr-defined]
    return module


@pytest.mark.parametrize(
    ("verdicts", "expected"),
    [
        ({}, Verdict.CERTIFIED),
        ({"front": Verdict.UNKNOWN}, Verdict.UNKNOWN),
        ({"front": Verdict.UNKNOWN, "side-": Verdict.REFUTED}, Verdict.REFUTED),
    ],
)
def test_interval_verdicts_combine(
    monkeypatch: pytest.MonkeyPatch, verdicts: dict[str, Verdict], expected: Verdict
) -> None:
    monkeypatch.setitem(sys.modules, "viscert.invariance.branch_and_bound", fake_engine(verdicts))
    seen: list[tuple[str, int]] = []
    cert = certify(flip_scenario(1.5), method="interval", progress=lambda s, n: seen.append((s, n)))
    assert cert.verdict is expected
    assert cert.arithmetic == "fake arithmetic" and cert.method == "interval"
    assert cert.margin == max(f.margin for f in cert.faces)
    assert len(seen) == len(cert.faces)
    if expected is Verdict.REFUTED:
        assert cert.counterexample is not None and cert.counterexample.simulation is not None


def test_missing_interval_engine_is_unknown_not_certified(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "viscert.invariance.branch_and_bound", None)
    cert = certify(flip_scenario(1.5), method="auto", grid=32)
    assert cert.verdict is Verdict.UNKNOWN
    assert "unavailable" in cert.reason


def test_sampling_margin_is_the_largest_face_sample() -> None:
    """The certificate margin is the largest face sample and no grid point exceeds it."""
    scenario = dataclasses.replace(paper_scenario(), gains=Gains(1.0, 2.0))  # front refuted
    cert = certify(scenario, method="sampling", grid=32)
    assert cert.verdict is Verdict.REFUTED
    assert cert.margin == max(f.margin for f in cert.faces)
    assert cert.margin == pytest.approx(los_closed_form(scenario), abs=1e-9)
    assert cert.margin >= brute_force_max(scenario)
    cex = cert.counterexample
    assert cex is not None and cex.constraint == "h2"
    model = model_for(scenario, cex.face)
    assert model.face.constraint.value == "h2"
    lead = scenario.leader
    assert abs(cex.v_L[0]) == lead.u_LM and abs(cex.v_L[1]) == lead.w_LM
