"""Closed-loop missions: the default one is safe, bad parameters fail visibly, and the
Filippov integrator agrees with a brute-force integration of
viscert.models.numeric.follower_inputs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from paper_law import paper_map
from viscert.mission.simulation import simulate_mission, switched_law
from viscert.models.leader_plan import EXIT_CAPTURE, leader_plan
from viscert.models.map_format import default_map
from viscert.models.numeric import follower_inputs, scenario_vector
from viscert.models.parameters import Gains, LawKind
from viscert.report.figures import mission_figures

#: A corner radius inside the safe interval (19) of viscert.models.turning for the default map.
GOOD_R_L = 3.0
#: Brute-force RK4 step [s] and horizon [s], and the agreement asked of the two integrators [m].
BRUTE_DT = 1e-2
BRUTE_T = 20.0
AGREE_ATOL = 1e-2


@pytest.fixture(scope="module")
def good():
    return simulate_mission(default_map(), R_L=GOOD_R_L)


def test_default_mission_is_safe(good) -> None:
    m = default_map()
    assert good.reached_goal
    assert good.max_h <= 0.0
    assert good.min_wall_clearance >= 0.0
    assert good.min_separation >= 2 * m.r_0
    assert not good.occluded
    assert good.max_leader_turn_rate <= m.scenario.leader.w_LM + 1e-12


def test_mission_is_deterministic(good) -> None:
    again = simulate_mission(default_map(), R_L=GOOD_R_L)
    np.testing.assert_array_equal(again.follower, good.follower)


def test_switched_law_matches_follower_inputs() -> None:
    """sigma_k = sign(f_k) reproduces the generated law exactly (the oracle)."""
    m = default_map()
    law, fi = switched_law(LawKind.LOS), follower_inputs(LawKind.LOS)
    par = scenario_vector(m.scenario)
    rng = np.random.default_rng(3)
    for _ in range(200):
        x, y, beta = rng.uniform(-4, -0.5), rng.uniform(-2, 2), rng.uniform(-1, 1)
        u_L, w_L = rng.uniform(0, 0.5), rng.uniform(-0.3, 0.3)
        sig = [math.copysign(1.0, v) for v in law.values(x, y, beta, *par)]
        got = law.inputs(x, y, beta, u_L, w_L, *sig, *par)
        want = [float(v) for v in fi(x, y, beta, u_L, w_L, *par)]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_filippov_integration_agrees_with_brute_force(good) -> None:
    """Fixed-step RK4 of the raw law (chattering on |r| = r_d) tracks the sliding solution."""
    m = default_map()
    plan, fi = leader_plan(m, GOOD_R_L), follower_inputs(m.scenario.law.kind)
    par = scenario_vector(m.scenario)
    L, F = m.start_leader, m.start_follower
    z = np.array([L.x, L.y, L.theta, F.x, F.y, F.theta])

    def rhs(z):
        w = plan.legs[0].turn_rate(z[0], z[1], z[2], plan.u_L, plan.k_L)
        c, s = math.cos(z[2]), math.sin(z[2])
        dx, dy = z[3] - z[0], z[4] - z[1]
        u_F, w_F = fi(c * dx + s * dy, -s * dx + c * dy, z[5] - z[2], plan.u_L, w, *par)
        return np.array(
            [
                plan.u_L * c,
                plan.u_L * s,
                w,
                float(u_F) * math.cos(z[5]),
                float(u_F) * math.sin(z[5]),
                float(w_F),
            ]
        )

    steps = round(BRUTE_T / BRUTE_DT)
    assert 12.0 - L.x - EXIT_CAPTURE > plan.u_L * BRUTE_T  # L is still in the first cell
    for _ in range(steps):
        k1 = rhs(z)
        k2 = rhs(z + BRUTE_DT / 2 * k1)
        k3 = rhs(z + BRUTE_DT / 2 * k2)
        k4 = rhs(z + BRUTE_DT * k3)
        z = z + BRUTE_DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    i = int(np.argmin(np.abs(good.t - BRUTE_T)))
    assert good.t[i] == pytest.approx(BRUTE_T)
    np.testing.assert_allclose(np.r_[good.leader[i], good.follower[i]], z, atol=AGREE_ATOL, rtol=0)


def test_heading_gain_below_the_region_loses_the_leader() -> None:
    m = default_map()
    bad = dataclasses.replace(m.scenario, gains=Gains(k1=1.0, k2=0.05))  # k2 << w_LM / alpha
    trace = simulate_mission(m, bad, R_L=GOOD_R_L)
    assert trace.h1.max() > 0.0


@pytest.mark.parametrize("R_L", [1.8, 4.6], ids=["too-small", "too-large"])
def test_turning_radius_outside_the_interval_hits_a_wall(R_L) -> None:
    trace = simulate_mission(default_map(), R_L=R_L)
    assert trace.min_wall_clearance < 0.0


def test_far_too_tight_turn_breaks_visibility_and_the_leader_bound() -> None:
    m = paper_map()  # under los-measured, w_L does not enter phidot: L stays in view here
    trace = simulate_mission(m, m.scenario, R_L=0.15)
    assert trace.max_h > 0.0 and trace.min_wall_clearance < 0.0
    assert trace.max_leader_turn_rate > m.scenario.leader.w_LM


def test_figures_are_written(good, tmp_path) -> None:
    m = default_map()
    paths = mission_figures(good, m, m.scenario, tmp_path)
    assert sorted(p.suffix for p in paths) == [".png", ".png", ".svg", ".svg"]
    assert all(p.stat().st_size > 0 for p in paths)


def test_svg_figures_are_byte_reproducible(good, tmp_path) -> None:
    m = default_map()
    first = mission_figures(good, m, m.scenario, tmp_path / "a")
    second = mission_figures(good, m, m.scenario, tmp_path / "b")
    for a, b in zip(first, second, strict=True):
        if a.suffix == ".svg":
            assert a.read_bytes() == b.read_bytes(), a.name
