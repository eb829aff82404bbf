"""The whole-mission tube check (verify/mission_tube.py): it proves the built-in plan, its
bounds never exceed what the replay measures, and its box bounds hold against dense
sampling of the boxes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from paper_law import paper_map
from viscert.invariance.certificate import Verdict
from viscert.mission.clearance import _lower_distance, _sight_clearance, prove_clearance
from viscert.mission.leader_tube import LeaderTube, leader_tube
from viscert.mission.simulation import simulate_mission
from viscert.mission.tune import LEADER_MARGIN, SAMPLE_DT
from viscert.mission.turns import follower_tube
from viscert.models.map_format import default_map
from viscert.models.parameters import Gains

GAINS, RADII = Gains(1.0, 1.14592), {0: 3.42}
#: Points per box side when a box's distance to the walls is sampled densely.
DENSE = 25
#: The replay (DOP853, rtol 1e-8, atol 1e-10) is off from the true solution by far less.
REPLAY_ATOL = 1e-7


@pytest.fixture(scope="module")
def mission():
    m = paper_map()  # GAINS and RADII were derived for the paper's law
    scenario = dataclasses.replace(m.scenario, gains=GAINS)
    trace = simulate_mission(m, scenario, R_L=RADII, sample_dt=SAMPLE_DT)
    leader = leader_tube(m, RADII)
    follower = follower_tube(m, scenario, trace, margin=LEADER_MARGIN, leader=leader)
    return m, scenario, trace, leader, follower


def test_the_built_in_mission_is_proved_and_bounded_by_the_replay(mission) -> None:
    m, scenario, trace, leader, follower = mission
    proof = prove_clearance(m, scenario, leader, follower.tube)
    assert proof.verdict is Verdict.CERTIFIED, proof.reason
    assert 0.0 <= proof.leader_clearance <= trace.leader_clearance.min()
    assert 0.0 <= proof.follower_clearance <= trace.follower_clearance.min()
    assert proof.h_max >= trace.max_h and proof.h_max <= 0.0
    assert proof.until >= trace.t[-1]


def test_replay_leader_poses_lie_in_the_leader_pose_boxes(mission) -> None:
    """At every replay sample L's pose lies in a pose box of some leader piece active then
    (the boxes the clearance check pairs with F): field, point turn and arc alike."""
    _, _, trace, leader, _ = mission
    pieces = np.concatenate([span.pose_boxes() for span in leader.spans])
    end = leader.spans[-1].end[1]
    for t, pose in zip(trace.t, trace.leader, strict=True):
        if t > end:
            break
        active = pieces[(pieces[:, 0] <= t) & (pieces[:, 1] >= t)]
        assert active.size, f"no leader piece at t = {t}"
        inside = np.all(
            (active[:, 2:5] - REPLAY_ATOL <= pose) & (pose <= active[:, 5:8] + REPLAY_ATOL), axis=1
        )
        assert inside.any(), f"L's replay pose {pose} at t = {t} is in no active pose box"


def test_replay_follower_lies_in_the_whole_mission_tube(mission) -> None:
    """The follower tube built from the leader tube (the main path, through the corner turn
    to the goal) holds every replay sample of F's polar state."""
    from viscert.models.numeric import cartesian_to_polar, leader_frame

    _, _, trace, _, follower = mission
    tube = follower.tube
    assert tube is not None and tube.failure is None
    L, F = trace.leader, trace.follower
    x, y, beta = leader_frame()(L[:, 0], L[:, 1], L[:, 2], F[:, 0], F[:, 1], F[:, 2])
    rho, theta, phi = (np.asarray(v) for v in cartesian_to_polar()(x, y, beta))
    theta = np.unwrap(theta)
    theta += (
        2.0 * np.pi * np.round((0.5 * (tube.lo[0, 1] + tube.hi[0, 1]) - theta[0]) / (2 * np.pi))
    )
    checked = 0
    for t, state in zip(trace.t, np.column_stack([rho, theta, phi]), strict=True):
        box = tube.hull(float(t), float(t))
        if box is None:
            break
        assert np.all(box[0] - REPLAY_ATOL <= state) and np.all(state <= box[1] + REPLAY_ATOL), (
            f"F's replay state {state} at t = {t} leaves the tube {box}"
        )
        checked += 1
    assert trace.t[checked - 1] >= trace.t[-1] - 0.1  # to the end of the mission


def test_no_leader_tube_or_short_follower_tube_is_unknown(mission) -> None:
    m, scenario, _, leader, follower = mission
    failed = LeaderTube((), {}, "disabled by the test")
    assert prove_clearance(m, scenario, failed, follower.tube).verdict is Verdict.UNKNOWN
    assert prove_clearance(m, scenario, leader, None).verdict is Verdict.UNKNOWN
    short = dataclasses.replace(
        follower.tube, t=follower.tube.t[:100], lo=follower.tube.lo[:100], hi=follower.tube.hi[:100]
    )
    result = prove_clearance(m, scenario, leader, short)
    assert result.verdict is Verdict.UNKNOWN and "ends at" in result.reason


def test_box_distance_bound_holds_against_dense_sampling() -> None:
    """_lower_distance(box) <= the wall distance at every one of DENSE^2 points of the box."""
    m = default_map()
    rng = np.random.default_rng(11)
    centre = np.column_stack([rng.uniform(-1.0, 16.0, 300), rng.uniform(-10.0, 4.0, 300)])
    half = rng.uniform(0.0, 0.6, (300, 2))
    lo, hi = centre - half, centre + half
    bound = _lower_distance(m, lo, hi)
    f = np.linspace(0.0, 1.0, DENSE)
    for i in range(300):
        xs, ys = (lo[i, j] + f * (hi[i, j] - lo[i, j]) for j in (0, 1))
        gx, gy = np.meshgrid(xs, ys)
        assert bound[i] <= m.wall_distance(gx, gy).min()


def test_sight_bound_is_negative_for_a_blocked_segment_and_holds_when_clear() -> None:
    """A segment through the inner corner's wall gets a negative bound; a clear one a bound
    below the dense minimum along every segment between the boxes' corners."""
    m = default_map()
    # Hall (y in [0, 3], x <= 12) to shaft (x in [12, 15]): (10, 0.2) -> (13, -2) cuts the wall.
    blocked = _sight_clearance(
        m,
        np.array([[10.0, 0.2]]),
        np.array([[10.05, 0.25]]),
        np.array([[13.0, -2.0]]),
        np.array([[13.05, -1.95]]),
    )
    assert blocked[0] < 0.0
    l_lo, l_hi = np.array([[4.0, 1.4]]), np.array([[4.1, 1.5]])
    f_lo, f_hi = np.array([[2.5, 1.3]]), np.array([[2.6, 1.45]])
    bound = _sight_clearance(m, l_lo, l_hi, f_lo, f_hi)[0]
    assert bound > 0.0
    s = np.linspace(0.0, 1.0, 400)
    for a in ((4.0, 1.4), (4.1, 1.5), (4.0, 1.5), (4.1, 1.4)):
        for b in ((2.5, 1.3), (2.6, 1.45), (2.5, 1.45), (2.6, 1.3)):
            qx, qy = a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])
            assert bound <= m.wall_distance(qx, qy).min()
