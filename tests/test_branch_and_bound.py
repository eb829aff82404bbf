"""The interval branch and bound against closed forms and dense brute-force sampling."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from flint import arb
from hypothesis import given, settings
from hypothesis import strategies as st
from viscert.invariance import branch_and_bound as bb
from viscert.invariance.certificate import FaceResult, Verdict
from viscert.invariance.certify import certify
from viscert.invariance.margin_enclosure import enclose_float, face_programs
from viscert.invariance.robust import robust_margin
from viscert.models.numeric import (
    FaceModel,
    constraint_values,
    face_model,
    face_models,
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
from viscert.models.visibility import Constraint, boundary_faces

#: Grid points per coordinate of the brute-force maximisation.
GRID = 241
#: Float noise allowed when comparing a proved bound with float evaluations.
FLOAT_ATOL = 1e-9
#: How far outside dK a counterexample state may be (it is a float point of a face).
ON_FACE_ATOL = 1e-9


def _scenario(
    kind: LawKind,
    k1: float,
    k2: float,
    *,
    collision: bool = True,
    w_LM: float = 0.3,
    forward_only: bool = False,
) -> Scenario:
    base = default_scenario()
    return Scenario(
        base.formation,
        LeaderBounds(0.5, w_LM, forward_only),
        Gains(k1, k2),
        FollowerLaw(kind),
        include_collision=collision,
    )


def _model(kind: LawKind, name: str, collision: bool = True) -> FaceModel:
    (face,) = [f for f in boundary_faces(collision) if f.name == name]
    return face_model(kind, face)


def _grid_max(model: FaceModel, scenario: Scenario) -> float:
    """Brute force: the largest robust margin on a GRID^d grid of the face."""
    axes = [np.linspace(lo, hi, GRID) for lo, hi in model.bounds(scenario)]
    pts = [a.ravel() for a in np.meshgrid(*axes, indexing="ij")]
    with np.errstate(all="ignore"):
        parts = model.parts(*pts, *scenario_vector(scenario))
        values = robust_margin(parts, scenario.gains.k1, scenario.gains.k2, scenario.leader)
    return float(np.max(values[np.isfinite(values)]))


def _check_counterexample(result: FaceResult, scenario: Scenario) -> None:
    """A refutation names a state on the face (h_k = 0, others <= 0) with hdot >= 0."""
    cx = result.counterexample
    assert cx is not None and cx.hdot >= -FLOAT_ATOL
    h = constraint_values()(*cx.q, *scenario_vector(scenario))
    values = dict(zip([c.value for c in Constraint], (float(v) for v in h), strict=False))
    assert abs(values[result.constraint]) < ON_FACE_ATOL
    active = [values["h1"], values["h2"]] + ([values["h3"]] if scenario.include_collision else [])
    assert max(active) < ON_FACE_ATOL


# (c) line of sight: side faces flip at k2 = w_LM / alpha --------------------------------
@pytest.mark.parametrize("collision", [True, False])
@pytest.mark.parametrize("name", ["side+", "side-"])
def test_los_side_face_flips_at_k2_equal_w_LM_over_alpha(name: str, collision: bool) -> None:
    alpha, w_LM = default_scenario().sensor.alpha, 0.3
    critical = w_LM / alpha
    model = _model(LawKind.LOS, name, collision)
    above = _scenario(LawKind.LOS, 1.0, critical * (1 + 1e-6), collision=collision)
    result = bb.bound_face(model, above)
    assert result.verdict is Verdict.CERTIFIED
    # On the side face hdot1 = -k2 alpha +- w_L, even at rho = 0 (no singularity).
    exact = Fraction(w_LM) - Fraction(above.gains.k2) * Fraction(alpha)  # of the float inputs
    assert exact <= Fraction(result.margin) <= exact + Fraction(FLOAT_ATOL)
    below = _scenario(LawKind.LOS, 1.0, critical * (1 - 1e-6), collision=collision)
    refuted = bb.bound_face(model, below)
    assert refuted.verdict is Verdict.REFUTED
    _check_counterexample(refuted, below)


def _front_closed_form(scenario: Scenario, phi: np.ndarray) -> np.ndarray:
    """max over theta and v_L of hdot2 at bearing phi on the front face (LOS law).

    hdot2 = rhodot - D sin(phi)/cos^2(phi) phidot with rhodot = -u_F cos(phi) - u_L cos(theta),
    u_F = k1 e + u_LM (e = D/cos(phi) - r_d > 0 on the front face), phidot = -k2 phi + w_L:
    the worst case |cos theta| = 1, w_L = -w_LM sign(phi) gives the expression below.
    """
    sensor, formation = scenario.sensor, scenario.formation
    k1, k2 = scenario.gains.k1, scenario.gains.k2
    u_LM, w_LM = scenario.leader.u_LM, scenario.leader.w_LM
    D = sensor.L_s * math.cos(sensor.alpha)
    e = D / np.cos(phi) - formation.r_d
    return (
        -(k1 * e + u_LM) * np.cos(phi)
        + u_LM
        + D * np.abs(np.tan(phi)) * (k2 * np.abs(phi) + w_LM) / np.cos(phi)
    )


def test_front_closed_form_matches_the_model() -> None:
    """The test's own closed form equals the model's robust margin maximised over theta."""
    scenario = _scenario(LawKind.LOS, 1.3, 0.9)
    model = _model(LawKind.LOS, "front")
    phi = np.linspace(-scenario.sensor.alpha, scenario.sensor.alpha, 61)
    theta = np.linspace(-math.pi, math.pi, 721)
    P, T = np.meshgrid(phi, theta, indexing="ij")
    parts = model.parts(P.ravel(), T.ravel(), *scenario_vector(scenario))
    values = robust_margin(parts, 1.3, 0.9, scenario.leader).reshape(P.shape)
    np.testing.assert_allclose(
        values.max(axis=1), _front_closed_form(scenario, phi), rtol=1e-12, atol=1e-12
    )


@settings(max_examples=12)
@given(st.floats(0.3, 4.0), st.floats(0.6, 3.0))
def test_los_front_face_margin_is_a_tight_upper_bound(k1: float, k2: float) -> None:
    scenario = _scenario(LawKind.LOS, k1, k2)
    alpha = scenario.sensor.alpha
    exact = float(np.max(_front_closed_form(scenario, np.linspace(-alpha, alpha, 20001))))
    result = bb.bound_face(_model(LawKind.LOS, "front"), scenario)
    if exact >= FLOAT_ATOL:
        assert result.verdict is Verdict.REFUTED
        _check_counterexample(result, scenario)
    elif exact < -bb.DEFAULT_MARGIN_TOL:
        assert result.verdict is Verdict.CERTIFIED
        assert exact - FLOAT_ATOL <= result.margin <= exact + 2 * bb.DEFAULT_MARGIN_TOL
    else:
        assert result.verdict is not Verdict.CERTIFIED or result.margin >= exact - FLOAT_ATOL


# (b) never certified where dense sampling finds hdot > 0 --------------------------------
@settings(max_examples=16)
@given(
    st.sampled_from([LawKind.LOS, LawKind.LOS_MEASURED]),
    st.sampled_from(["side+", "side-", "front", "collision", "corner+front:h2"]),
    st.floats(0.2, 4.0),
    st.floats(0.2, 3.0),
    st.booleans(),
)
def test_never_certified_where_sampling_finds_positive_margin(
    kind: LawKind, name: str, k1: float, k2: float, forward_only: bool
) -> None:
    scenario = _scenario(kind, k1, k2, forward_only=forward_only)
    model = _model(kind, name)
    result = bb.bound_face(model, scenario)
    sampled = _grid_max(model, scenario)
    if sampled > 0.0:
        assert result.verdict is not Verdict.CERTIFIED
    if result.verdict is Verdict.CERTIFIED:
        assert sampled <= result.margin + FLOAT_ATOL
    elif result.verdict is Verdict.REFUTED:
        _check_counterexample(result, scenario)


# (d) the fixed law: unbounded varphidot at the field centre ------------------------------
@pytest.mark.parametrize("gains", [(1.0, 2.0), (6.0, 8.0)])
@pytest.mark.parametrize("name", ["side+", "collision"])
def test_fixed_law_is_refuted_or_unknown(name: str, gains: tuple[float, float]) -> None:
    scenario = _scenario(LawKind.FIXED, *gains)
    result = bb.bound_face(_model(LawKind.FIXED, name), scenario, max_boxes=5000)
    assert result.verdict in (Verdict.REFUTED, Verdict.UNKNOWN)
    if result.verdict is Verdict.REFUTED:
        _check_counterexample(result, scenario)


def test_fixed_law_box_around_field_centre_never_proves() -> None:
    """On the side face the desired position (rho = r_d, theta = pi + gamma) is singular."""
    scenario = _scenario(LawKind.FIXED, 6.0, 8.0)
    model = _model(LawKind.FIXED, "side+")
    programs = face_programs(model.split, model.free, False)
    r_d = scenario.formation.r_d
    widths = np.array([1e-1, 1e-3, 1e-6])
    lo = np.stack([r_d - widths, math.pi - 2 * widths], axis=1)
    hi = np.stack([r_d + widths, np.full(3, math.pi)], axis=1)
    enclosure, _ = enclose_float(
        programs,
        lo,
        hi,
        scenario_vector(scenario),
        (6.0, 8.0, scenario.leader.u_LM, scenario.leader.w_LM),
    )
    assert np.all(~(enclosure.hi < 0.0))


# singular rho -> 0 -----------------------------------------------------------------------
def test_rho_zero_singularity_is_never_certified() -> None:
    """LOS-measured without the collision face: 1/rho terms at rho = 0 stay unresolved."""
    scenario = _scenario(LawKind.LOS_MEASURED, 3.0, 3.0, collision=False)
    model = _model(LawKind.LOS_MEASURED, "side+", collision=False)
    result = bb.bound_face(model, scenario, max_boxes=20000)
    assert result.verdict is not Verdict.CERTIFIED
    if result.verdict is Verdict.UNKNOWN:
        assert any(box["rho"][0] == 0.0 for box in result.unresolved)
        assert result.boxes < 20000


# the arb re-check is not optional --------------------------------------------------------
def test_float_proof_alone_never_certifies(monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = _scenario(LawKind.LOS, 2.0, 0.8)
    model = _model(LawKind.LOS, "front")
    assert bb.bound_face(model, scenario).verdict is Verdict.CERTIFIED
    monkeypatch.setattr(bb, "arb_upper", lambda *args, **kwargs: arb(1))
    result = bb.bound_face(model, scenario, max_boxes=2000)
    assert result.verdict is Verdict.UNKNOWN


def test_certificate_names_the_arithmetic() -> None:
    certificate = certify(_scenario(LawKind.LOS, 2.0, 0.8), method="interval")
    assert certificate.verdict is Verdict.CERTIFIED
    assert certificate.arithmetic == (
        "float64 intervals with outward rounding (search) "
        "+ arb ball re-check of every proved box (python-flint)"
    )
    assert certificate.margin == max(f.margin for f in certificate.faces) < 0.0
    refuted = certify(_scenario(LawKind.LOS, 1.0, 2.0), method="interval")
    assert refuted.verdict is Verdict.REFUTED and refuted.counterexample is not None


def test_other_sensor_scenario_agrees_with_sampling() -> None:
    """A different sensor and formation, every face of the LOS-measured law."""
    sensor = Sensor(alpha=math.radians(40.0), L_s=6.0)
    scenario = Scenario(
        Formation(0.3, 2.0, sensor),
        LeaderBounds(0.4, 0.2),
        Gains(1.5, 1.2),
        FollowerLaw(LawKind.LOS_MEASURED),
    )
    for model in face_models(LawKind.LOS_MEASURED, True):
        result = bb.bound_face(model, scenario)
        sampled = _grid_max(model, scenario)
        assert result.verdict is not Verdict.CERTIFIED or sampled <= result.margin + FLOAT_ATOL
        assert sampled <= 0.0 or result.verdict is not Verdict.CERTIFIED
