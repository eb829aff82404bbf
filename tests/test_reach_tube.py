"""Finite-horizon tubes: a kept box is never left under bang-bang leaders; losses replay."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
from test_reach_family import formation_k15
from viscert.models.numeric import polar_to_cartesian
from viscert.models.parameters import FollowerLaw, LawKind, default_scenario
from viscert.reachability.replay import LeaderSignal, replay
from viscert.reachability.screen import candidate_signals, screen
from viscert.reachability.tube import box_in_k, polar_box, tube

#: Start states drawn from a kept box, and random bang-bang leaders tried on them.
BOX_STATES = 64
RANDOM_SIGNALS = 8


def test_polar_box_encloses_the_cartesian_box() -> None:
    rng = np.random.default_rng(4)
    assert polar_box((0.01, 0.0, 0.0), 0.05) is None  # contains L
    for centre in ((-1.5, 0.2, 0.1), (1.0, 2.0, -2.0), (2.0, -0.01, 3.1)):
        box = polar_box(centre, 0.05)
        assert box is not None
        lo, hi = box
        for _ in range(200):
            q = np.array(centre) + rng.uniform(-0.05, 0.05, 3)
            rho = math.hypot(q[0], q[1])
            phi = math.remainder(math.atan2(-q[1], -q[0]) - q[2], 2 * math.pi)
            theta = math.atan2(q[1], q[0])
            turns = [theta + 2 * math.pi * k for k in (-1, 0, 1)]
            assert lo[0] <= rho <= hi[0] and lo[2] <= phi <= hi[2]
            assert any(lo[1] <= t <= hi[1] for t in turns)


def test_box_in_k_rejects_boxes_that_touch_the_boundary() -> None:
    scenario = default_scenario()
    alpha, D = scenario.sensor.alpha, scenario.sensor.front_distance
    assert box_in_k(scenario, np.array([1.0, 3.0, -0.1]), np.array([1.2, 3.1, 0.1]))
    assert not box_in_k(scenario, np.array([1.0, 3.0, -0.1]), np.array([1.2, 3.1, alpha]))
    assert not box_in_k(scenario, np.array([1.0, 3.0, -0.1]), np.array([D, 3.1, 0.1]))
    assert not box_in_k(scenario, np.array([0.3, 3.0, -0.1]), np.array([1.2, 3.1, 0.1]))


def test_kept_box_is_never_left_by_bang_bang_leaders() -> None:
    """Under-tuned formation, a box near the front: kept for T, so no leader may break it."""
    scenario = formation_k15()
    x, y, beta = polar_to_cartesian(3.8, 2.9, 0.3)
    centre = (float(x), float(y), float(beta))
    radius, horizon = 0.03, 1.0
    result = tube(scenario, centre, radius, horizon, search=False)
    assert result.verdict == "kept" and result.proved_until == horizon
    rng = np.random.default_rng(9)
    states = np.array(centre) + rng.uniform(-radius, radius, (BOX_STATES, 3))
    u_lo, u_hi = scenario.leader.u_L_interval
    w = scenario.leader.w_LM
    signals = candidate_signals(scenario, horizon)
    for _ in range(RANDOM_SIGNALS):
        times = np.sort(rng.uniform(0, horizon, 4))
        inputs = tuple(
            (float(rng.choice([u_lo, u_hi])), float(rng.choice([-w, w]))) for _ in range(5)
        )
        signals.append(LeaderSignal((0.0, *map(float, times), horizon), inputs))
    for signal in signals:
        assert np.all(np.isinf(screen(scenario, states, signal)))


def test_fixed_law_box_is_lost_with_a_replayed_witness() -> None:
    scenario = dataclasses.replace(default_scenario(), law=FollowerLaw(LawKind.FIXED))
    result = tube(scenario, (-1.0, 0.1, 0.0), 0.02, 5.0)
    assert result.verdict == "lost" and result.witness is not None
    assert result.witness["replay"]["leaves_K"]
    assert result.witness["replay"]["t_exit"] <= 5.0
    leader = result.witness["leader"]
    signal = LeaderSignal(
        tuple(leader["times"]), tuple(zip(leader["u_L"], leader["w_L"], strict=True))
    )
    again = replay(scenario, tuple(result.witness["q0"]), signal)
    assert again.leaves_K and again.t_exit is not None
    assert result.proved_until <= again.t_exit


def test_certified_formation_box_is_kept() -> None:
    result = tube(default_scenario(), (-1.5, 0.0, 0.0), 0.05, 2.0, search=False)
    assert result.verdict == "kept" and result.steps > 0


def test_cartesian_box_file_gives_the_same_tube_as_centre_and_radius(tmp_path) -> None:
    """--from FILE with {"lower", "upper"} is the same start set as --from X,Y,BETA with
    --from-radius d, so the same proof."""
    from viscert.cli.reach_start import read_start_boxes
    from viscert.reachability.tube import boxes_tube

    scenario = dataclasses.replace(formation_k15(), law=FollowerLaw(LawKind.LOS))
    x, y, beta = polar_to_cartesian(3.8, 2.9, 0.3)
    centre, radius = (float(x), float(y), float(beta)), 0.03
    path = tmp_path / "box.json"
    lower = [c - radius for c in centre]
    upper = [c + radius for c in centre]
    path.write_text(json.dumps({"lower": lower, "upper": upper}))
    from_file = boxes_tube(scenario, read_start_boxes(str(path)), 0.5, search=False)
    direct = tube(scenario, centre, radius, 0.5, search=False)
    assert from_file.verdict == direct.verdict == "kept"
    assert from_file.proved_until == direct.proved_until and from_file.steps == direct.steps


def test_polar_boxes_file_kept_is_never_left_by_bang_bang_leaders(tmp_path) -> None:
    """Two boxes in the --boxes format (theta over a full turn): kept for T, so states drawn
    from them never leave K under the screen's bang-bang leaders."""
    from viscert.cli.reach_start import read_start_boxes
    from viscert.reachability.tube import boxes_tube

    scenario = dataclasses.replace(formation_k15(), law=FollowerLaw(LawKind.LOS))
    boxes = [
        {"rho": [1.4, 1.6], "phi": [-0.1, 0.1], "theta": [-math.pi, math.pi]},
        {"rho": [3.0, 3.1], "phi": [0.2, 0.25], "theta": [2.0, 2.5]},
    ]
    path = tmp_path / "boxes.json"
    path.write_text(json.dumps({"coordinates": "polar", "boxes": boxes}))
    horizon = 0.5
    result = boxes_tube(scenario, read_start_boxes(str(path)), horizon, search=False)
    assert result.verdict == "kept" and [b["verdict"] for b in result.start_boxes] == [
        "kept",
        "kept",
    ]
    rng = np.random.default_rng(11)
    rows = []
    for box in boxes:
        for _ in range(BOX_STATES // 2):
            rho, phi, theta = (rng.uniform(box[k][0], box[k][1]) for k in ("rho", "phi", "theta"))
            rows.append(polar_to_cartesian(rho, theta, phi))
    states = np.array(rows, dtype=float)
    for signal in candidate_signals(scenario, horizon):
        assert np.all(np.isinf(screen(scenario, states, signal)))


def test_a_box_file_with_one_box_lost_is_not_kept(tmp_path) -> None:
    """The fixed law from a box next to the side face: lost (replayed) or unknown, never kept,
    and proved_until is the least over the boxes."""
    from viscert.cli.reach_start import read_start_boxes
    from viscert.reachability.tube import boxes_tube

    scenario = dataclasses.replace(default_scenario(), law=FollowerLaw(LawKind.FIXED))
    path = tmp_path / "box.json"
    path.write_text(json.dumps({"lower": [-1.02, 0.08, -0.02], "upper": [-0.98, 0.12, 0.02]}))
    result = boxes_tube(scenario, read_start_boxes(str(path)), 5.0)
    assert result.verdict == "lost" and result.witness is not None
    assert result.proved_until == min(b["proved_until"] for b in result.start_boxes) < 5.0
