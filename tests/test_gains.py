"""The certified gain region against the line-of-sight closed forms and the certifier itself."""

from __future__ import annotations

import dataclasses
import math
from typing import cast

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paper_law import paper_scenario
from scipy.optimize import OptimizeResult, minimize_scalar
from viscert.gains.polygon import contains
from viscert.gains.region import gain_region
from viscert.invariance.certificate import Verdict
from viscert.invariance.certify import certify
from viscert.models.parameters import Gains

#: The least k1 / k2_min may exceed the closed form by at most this (issue: 0.5 %).
CLOSED_FORM_RTOL = 5e-3
#: The query k2 of the least-k1 test.
K2_QUERY = 2.0


def least_k1_closed_form(scenario, k2: float) -> float:
    """Line of sight: the least k1 from the front face (1-D in phi) and the collision face.

    Front face, worst case over theta and v_L:
    -(k1 e + u_LM) cos(phi) + u_LM + D |tan phi| (k2 |phi| + w_LM) / cos(phi) < 0,
    e = D / cos(phi) - r_d, D = L_s cos(alpha); collision face:
    (k1 (2 r_0 - r_d) - u_LM) cos(alpha) + u_LM < 0.
    """
    sensor, formation, leader = scenario.sensor, scenario.formation, scenario.leader
    D, r_d, u, w = sensor.front_distance, formation.r_d, leader.u_LM, leader.w_LM

    def needed(phi: float) -> float:
        e = D / math.cos(phi) - r_d
        top = u * (1 - math.cos(phi)) + D * abs(math.tan(phi)) * (k2 * abs(phi) + w) / math.cos(phi)
        return top / (e * math.cos(phi))

    grid = np.linspace(0.0, sensor.alpha, 2001)
    best = grid[int(np.argmax([needed(p) for p in grid]))]
    lo, hi = max(0.0, best - sensor.alpha / 2000), min(sensor.alpha, best + sensor.alpha / 2000)
    # scipy's stubs return `object` from minimize_scalar; it is an OptimizeResult
    fine = cast(
        OptimizeResult,
        minimize_scalar(lambda p: -needed(p), bounds=(lo, hi), method="bounded"),
    )
    front = max(needed(best), -fine.fun, needed(sensor.alpha))
    a = sensor.alpha
    collision = u * (1 - math.cos(a)) / ((r_d - 2 * formation.r_0) * math.cos(a))
    return max(front, collision)


@pytest.fixture(scope="module")
def region():
    return gain_region(paper_scenario(), k2=K2_QUERY)


def test_k2_min_matches_the_side_face_closed_form(region) -> None:
    sc = paper_scenario()
    exact = sc.leader.w_LM / sc.sensor.alpha
    assert region.k2_min is not None
    assert exact <= region.k2_min <= exact * (1 + CLOSED_FORM_RTOL)
    assert region.k2_min_lower <= exact * (1 + 1e-9)


def test_least_k1_matches_the_front_face_closed_form(region) -> None:
    exact = least_k1_closed_form(paper_scenario(), K2_QUERY)
    assert region.k1_min is not None
    assert exact <= region.k1_min <= exact * (1 + CLOSED_FORM_RTOL)
    assert region.k1_min_lower <= exact * (1 + 1e-9)


def test_just_below_the_least_k1_is_refuted(region) -> None:
    exact = least_k1_closed_form(paper_scenario(), K2_QUERY)
    below = dataclasses.replace(paper_scenario(), gains=Gains(exact * 0.99, K2_QUERY))
    assert certify(below, method="interval").verdict is Verdict.REFUTED


def test_every_vertex_is_certified(region) -> None:
    assert len(region.vertices) >= 3
    for k1, k2 in region.vertices:
        sc = dataclasses.replace(paper_scenario(), gains=Gains(k1, k2))
        assert certify(sc, method="interval").verdict is Verdict.CERTIFIED


def test_halfplanes_describe_the_vertices(region) -> None:
    rows = np.array(region.halfplanes)
    for vertex in region.vertices:
        assert np.all(rows[:, :2] @ np.array(vertex) <= rows[:, 2] + 1e-9)
    # counter-clockwise: positive signed area
    v = np.array(region.vertices)
    area = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    assert area > 0.0


@settings(max_examples=6)
@given(weights=st.lists(st.floats(0.01, 1.0), min_size=3, max_size=3))
def test_convex_combinations_inside_are_certified(region, weights) -> None:
    v = np.array(region.vertices)
    idx = [0, len(v) // 2, len(v) - 1]
    w = np.array(weights) / np.sum(weights)
    k = w @ v[idx]
    sc = dataclasses.replace(paper_scenario(), gains=Gains(float(k[0]), float(k[1])))
    assert certify(sc, method="interval").verdict is Verdict.CERTIFIED


@settings(max_examples=6)
@given(k1=st.floats(0.05, 20.0), k2=st.floats(0.05, 20.0))
def test_points_outside_the_sampled_boundary_are_refuted(region, k1, k2) -> None:
    outer = np.array(region.outer)
    # Stay clearly outside the sampled true boundary (the outer polygon of the cuts).
    if contains(outer, np.array([k1, k2]), atol=0.05):
        return
    sc = dataclasses.replace(paper_scenario(), gains=Gains(k1, k2))
    assert certify(sc, method="interval").verdict is Verdict.REFUTED


def test_an_empty_region_names_the_face() -> None:
    # A tiny search box below k2_min: the side faces exclude every gain pair.
    region = gain_region(paper_scenario(), k1_max=5.0, k2_max=0.3)
    assert region.empty
    assert "side" in region.empty_reason
