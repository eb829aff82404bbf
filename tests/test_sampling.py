"""The sampling falsifier and the counterexample simulation, vs brute force and closed forms."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from viscert.invariance.certificate import Counterexample
from viscert.invariance.sampling import (
    centre_probes,
    checked_margin,
    falsify,
    grid_maximum,
    margin_at,
    model_for,
    refine,
    sample_face,
    to_counterexample,
)
from viscert.invariance.simulate import LEAVE_TOL, simulate_counterexample
from viscert.models.numeric import FaceModel, face_models, scenario_vector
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

#: The sampled maximum of a 1-D-or-smooth LOS face agrees with the closed form to this.
CLOSED_FORM_ATOL = 1e-6
#: Brute force and the vectorised kernel evaluate the same floats: only rounding differs.
KERNEL_RTOL = 1e-12
KERNEL_ATOL = 1e-12
#: Points of the test's own 1-D oracle grid of the LOS front face.
ORACLE_POINTS = 200_001


def vertex_max(parts: tuple[np.ndarray, ...], scenario: Scenario) -> np.ndarray:
    """max over the vertices of the leader box of hdot, by enumeration (test oracle)."""
    c0, c1, c2, b_u, b_w = parts
    k1, k2 = scenario.gains.k1, scenario.gains.k2
    lead = scenario.leader
    values = [
        c0 + k1 * c1 + k2 * c2 + b_u * u + b_w * w
        for u, w in itertools.product(lead.u_L_interval, (-lead.w_LM, lead.w_LM))
    ]
    return np.max(values, axis=0)


@st.composite
def los_scenarios(draw: st.DrawFn, kind: LawKind = LawKind.LOS) -> Scenario:
    """Valid LOS-type scenarios by construction (2 r_0 < r_d < L_s cos(alpha))."""
    alpha = math.radians(draw(st.floats(10.0, 70.0)))
    L_s = draw(st.floats(1.0, 8.0))
    front = L_s * math.cos(alpha)
    r_0 = draw(st.floats(0.02, 0.2)) * front
    r_d = 2 * r_0 + draw(st.floats(0.05, 0.95)) * (front - 2 * r_0)
    return Scenario(
        formation=Formation(r_0=r_0, r_d=r_d, sensor=Sensor(alpha=alpha, L_s=L_s)),
        leader=LeaderBounds(
            draw(st.floats(0.05, 2.0)), draw(st.floats(0.0, 1.5)), draw(st.booleans())
        ),
        gains=Gains(draw(st.floats(0.05, 6.0)), draw(st.floats(0.05, 6.0))),
        law=FollowerLaw(kind),
    )


def los_closed_form(scenario: Scenario) -> float:
    """max over dK of the robust hdot for the LOS law, from the closed forms."""
    sen, form, lead, g = scenario.sensor, scenario.formation, scenario.leader, scenario.gains
    alpha, u, w = sen.alpha, lead.u_LM, lead.w_LM
    D = sen.front_distance
    side = -g.k2 * alpha + w  # phidot = -k2 phi + w_L on phi = +-alpha
    phi = np.linspace(-alpha, alpha, ORACLE_POINTS)
    e = D / np.cos(phi) - form.r_d
    front = (
        -(g.k1 * e + u) * np.cos(phi)
        + u
        + D * np.abs(np.tan(phi)) * (g.k2 * np.abs(phi) + w) / np.cos(phi)
    ).max()
    collision = (g.k1 * (2 * form.r_0 - form.r_d) - u) * math.cos(alpha) + u
    return max(side, float(front), collision)


def test_kernel_matches_brute_force_loop() -> None:
    """grid_maximum == a point-by-point loop with the leader box enumerated."""
    scenario = dataclasses.replace(default_scenario(), gains=Gains(0.7, 1.3))
    for model in face_models(LawKind.LOS)[:4]:
        bounds = model.bounds(scenario)
        axes = [np.linspace(lo, hi, n) for (lo, hi), n in zip(bounds, (17, 13), strict=True)]
        params = scenario_vector(scenario)
        loop = max(
            float(vertex_max(model.parts(a, b, *params), scenario))
            for a in axes[0]
            for b in axes[1]
        )
        _, value, count = grid_maximum(model, scenario, axes)
        assert count == 17 * 13
        assert_allclose(value, loop, rtol=KERNEL_RTOL, atol=KERNEL_ATOL)


@given(los_scenarios())
def test_los_sampled_margin_matches_closed_form(scenario: Scenario) -> None:
    """Sampled max over every face (corners included) == the LOS closed form."""
    worst = max(s.margin for s in falsify(scenario, grid=64))
    oracle = los_closed_form(scenario)
    assert worst <= oracle + CLOSED_FORM_ATOL
    assert worst >= oracle - CLOSED_FORM_ATOL * max(1.0, abs(oracle))


def _margin_at_point(model: FaceModel, scenario: Scenario, free: Sequence[float]) -> float:
    """margin_at at one point: it broadcasts scalars, though annotated for arrays only."""
    return float(margin_at(model, scenario, *free))  # pyright: ignore[reportArgumentType]


def test_refine_never_lowers_the_margin() -> None:
    scenario = default_scenario()
    model = model_for(scenario, "front")
    bounds = model.bounds(scenario)
    start = (0.3, 1.0)
    value = _margin_at_point(model, scenario, start)
    free, refined, _ = refine(model, scenario, start, value, (0.1, 0.5), bounds)
    assert refined >= value
    assert_allclose(_margin_at_point(model, scenario, free), refined, rtol=KERNEL_RTOL)
    assert all(lo <= v <= hi for v, (lo, hi) in zip(free, bounds, strict=True))


def test_falsify_is_deterministic_with_random_points() -> None:
    scenario = default_scenario()
    first = falsify(scenario, grid=32, random_points=5000, seed=7)
    again = falsify(scenario, grid=32, random_points=5000, seed=7)
    assert [(s.face, s.free, s.margin, s.points) for s in first] == [
        (s.face, s.free, s.margin, s.points) for s in again
    ]


def fixed_scenario(gamma_deg: float = 20.0) -> Scenario:
    return dataclasses.replace(
        default_scenario(), law=FollowerLaw(LawKind.FIXED, math.radians(gamma_deg))
    )


@given(
    st.floats(0.02, 0.2),
    st.floats(0.05, 0.95),
    st.floats(-179.0, 180.0),
    st.booleans(),
)
def test_fixed_law_centre_lies_on_both_side_faces(
    r0_frac: float, rd_frac: float, gamma_deg: float, collision: bool
) -> None:
    """The field centre (rho = r_d, theta = gamma + pi) is inside every side-face box."""
    sensor = Sensor(alpha=math.radians(30.0), L_s=4.0)
    r_0 = r0_frac * sensor.front_distance
    r_d = 2 * r_0 + rd_frac * (sensor.front_distance - 2 * r_0)
    scenario = Scenario(
        Formation(r_0, r_d, sensor),
        LeaderBounds(0.5, 0.3),
        Gains(1.0, 2.0),
        FollowerLaw(LawKind.FIXED, math.radians(gamma_deg)),
        include_collision=collision,
    )
    theta_c = math.atan2(-math.sin(scenario.law.gamma), -math.cos(scenario.law.gamma))
    for face in ("side+", "side-"):
        model = model_for(scenario, face)
        (rho_lo, rho_hi), (th_lo, th_hi) = model.bounds(scenario)
        assert rho_lo <= r_d <= rho_hi and th_lo <= theta_c <= th_hi
        probes = centre_probes(model, scenario, model.bounds(scenario))
        assert probes is not None and probes.shape[0] > 0


def test_fixed_law_margin_grows_like_inverse_distance() -> None:
    """eps * max margin at distance eps from the centre tends to a positive constant."""
    scenario = fixed_scenario(20.0)
    r_d, g = scenario.formation.r_d, scenario.law.gamma
    angles = np.linspace(-np.pi, np.pi, 720, endpoint=False)
    for face in ("side+", "side-"):
        model = model_for(scenario, face)
        scaled = []
        for eps in (1e-4, 1e-5):
            x = -r_d * math.cos(g) + eps * np.cos(angles)
            y = -r_d * math.sin(g) + eps * np.sin(angles)
            scaled.append(eps * margin_at(model, scenario, np.hypot(x, y), np.arctan2(y, x)).max())
        assert scaled[0] > 0.1
        assert_allclose(scaled[0], scaled[1], rtol=1e-2)


def test_fixed_law_refuted_by_probes_on_a_coarse_grid() -> None:
    scenario = fixed_scenario(20.0)
    model = model_for(scenario, "side+")
    sample = sample_face(model, scenario, grid=4)
    assert sample.margin > 1e3  # near the centre, not on the 4 x 4 grid
    assert checked_margin(scenario, sample.face, sample.free) > 0


def test_counterexample_simulation_leaves_k() -> None:
    """LOS with k2 < w_LM / alpha: phi drifts past alpha under the worst constant w_L."""
    scenario = dataclasses.replace(default_scenario(), gains=Gains(3.0, 0.4))
    sample = sample_face(model_for(scenario, "side+"), scenario, grid=16)
    assert sample.margin > 0
    cex = to_counterexample(scenario, sample)
    sim = simulate_counterexample(scenario, cex)
    assert sim["leaves_K"] is True
    assert sim["max_h"] >= LEAVE_TOL
    assert 0.0 < sim["t_exit"] < sim["horizon"]


def test_zero_margin_only_touches_the_boundary() -> None:
    """k2 alpha = w_LM exactly: phidot = 0 on phi = alpha, so h1 stays at 0."""
    sensor = Sensor(alpha=0.5, L_s=4.0)
    scenario = Scenario(
        Formation(0.2, 1.5, sensor),
        LeaderBounds(0.5, 0.5),
        Gains(3.0, 1.0),
        FollowerLaw(LawKind.LOS),
    )
    model = model_for(scenario, "side+")
    free = (3.0, 0.4)
    margin = _margin_at_point(model, scenario, free)
    assert margin == 0.0 and checked_margin(scenario, "side+", free) == 0
    sample = dataclasses.replace(sample_face(model, scenario, grid=4), free=free, margin=margin)
    cex = to_counterexample(scenario, sample)
    sim = simulate_counterexample(scenario, cex)
    assert sim["leaves_K"] is False
    assert sim["max_h"] < LEAVE_TOL
    assert "touches" in sim["status"]


def test_simulation_of_a_state_already_outside() -> None:
    scenario = default_scenario()
    cex = Counterexample("side+", "h1", (-2.0, 0.0, -1.0), (0.5, 0.3), 1.0)
    sim = simulate_counterexample(scenario, cex)
    assert sim["leaves_K"] is True and sim["t_exit"] == 0.0


@pytest.mark.parametrize("face", ["front", "corner+front:h2"])
def test_counterexample_state_is_on_the_face(face: str) -> None:
    """q of a counterexample satisfies h_k = 0 of its face (to rounding)."""
    from viscert.invariance.simulate import constraint_function

    scenario = default_scenario()
    sample = sample_face(model_for(scenario, face), scenario, grid=32)
    cex = to_counterexample(scenario, sample)
    (h,) = constraint_function(cex.constraint)(*cex.q, *scenario_vector(scenario))
    assert abs(float(h)) < 1e-12
