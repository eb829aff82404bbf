"""The sampled follower's box tube (:mod:`viscert.mission.sampled_tube`) against its oracles.

* a zero time model gives exactly the continuous-time tube, and the rates with zero
  disturbance are the closed loop's, symbolically;
* the bounds of d and delta hold against a dense evaluation of the independent law of
  :mod:`sampled_loop` (typed in from the paper) at pairs of states and errors, and are tight
  enough to be reached (so the check can fail);
* the tube encloses the sampled mission replay at every recorded step: several seeds,
  errors at the corners of their box, several phases of the first sample.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, cast

import numpy as np
import pytest
import sympy as sp
from sampled_loop import law
from test_mission_budget import hall_map
from test_sampled_data import loop_of
from viscert.mission import sampled_replay
from viscert.mission.follower_tube import SCHEDULE_WINDOW, Reach, reach
from viscert.mission.leader_tube import LeaderTube, leader_tube
from viscert.mission.sampled_tube import (
    d_u,
    d_w,
    disturbance_bounds,
    law_split,
    sampled_law,
    sampled_reach,
)
from viscert.mission.simulation import simulate_mission
from viscert.mission.turns import start_box
from viscert.models.cellmap import CellMap
from viscert.models.closed_loop import polar_closed_loop
from viscert.models.numeric import leader_frame, scenario_vector
from viscert.models.parameters import DEG, FollowerLaw, Gains, LawKind, TimeModel

#: A short hall (its mission takes about 10 s): tube and replays in seconds.
HALL = 8.0
GAINS = Gains(0.95, 1.9)
TIME = TimeModel(sample_period=0.05, latency=0.02, range_noise=0.02, bearing_noise=0.5 * DEG)
#: The replay's integration error (solve_ivp rtol 1e-8 on states of order 10 m), far below
#: the tube's widths; a replay state may lie this far outside a box and still count as inside.
REPLAY_ATOL = 1e-6
#: Points of the dense check of the disturbance bounds.
DENSE = 200_000


@functools.cache
def _mission(time: TimeModel, kind: LawKind = LawKind.LOS_MEASURED) -> tuple[CellMap, LeaderTube]:
    cellmap = hall_map(HALL)
    law = FollowerLaw(kind)
    scenario = dataclasses.replace(cellmap.scenario, gains=GAINS, time=time, law=law)
    cellmap = dataclasses.replace(cellmap, scenario=scenario)
    return cellmap, leader_tube(cellmap, {})


@functools.cache
def _tube(
    time: TimeModel, t_end: float | None = None, kind: LawKind = LawKind.LOS_MEASURED
) -> Reach:
    cellmap, lt = _mission(time, kind)
    end = lt.spans[-1].end[1] if t_end is None else t_end
    scenario = cellmap.scenario
    schedule = lt.schedule(lt.spans[-1].end[1], SCHEDULE_WINDOW)
    assert schedule is not None
    return sampled_reach(
        scenario.law.kind, scenario_vector(scenario), time, start_box(cellmap), schedule, end
    )


def test_a_zero_time_model_gives_exactly_the_continuous_tube() -> None:
    cellmap, lt = _mission(TimeModel())
    scenario = cellmap.scenario
    schedule = lt.schedule(lt.spans[-1].end[1], SCHEDULE_WINDOW)
    assert schedule is not None
    today = reach(scenario.law.kind, scenario_vector(scenario), start_box(cellmap), schedule, 2.0)
    tube = _tube(TimeModel(), 2.0)
    assert today.failure is None and tube.failure is None
    for a, b in ((today.t, tube.t), (today.lo, tube.lo), (today.hi, tube.hi)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("kind", [LawKind.LOS_MEASURED, LawKind.LOS])
def test_without_disturbance_the_rates_are_the_closed_loops(kind: LawKind) -> None:
    split = law_split(kind)
    zero = {d_u: 0, d_w: 0, **{d: 0 for d in split.delta}}
    closed = polar_closed_loop(kind).rates
    for i, mine in enumerate(split.rates):
        theirs = cast(sp.Expr, closed[i])
        assert sp.simplify(mine.xreplace(zero) - theirs) == 0
    assert len(split.rates) == closed.rows


def test_the_disturbance_bounds_hold_against_a_dense_evaluation() -> None:
    """Every pair q(t), q(s) in the hull and error in its box: the held command law(q(s) + e)
    is g(q(t), sign(a(q(t)) + delta)) + d with |delta|, |d| within the bounds."""
    cellmap, _ = _mission(TIME)
    # A horizon long enough that the speed bound does not bind: every pair of the box counts.
    time = dataclasses.replace(TIME, sample_period=5.0)
    scenario = dataclasses.replace(cellmap.scenario, time=time)
    loop = loop_of(scenario)
    lo, hi = np.array([1.40, -3.3, -0.08]), np.array([1.62, -3.0, 0.06])  # straddles r_d
    bounds = disturbance_bounds(
        sampled_law(LawKind.LOS_MEASURED),
        scenario_vector(scenario),
        time,
        (lo, hi),
        (lo, hi),
        ((0.0, scenario.leader.u_LM), (-0.1, 0.1)),
    )
    rng = np.random.default_rng(11)
    now, then = (rng.uniform(lo, hi, size=(DENSE, 3)) for _ in range(2))
    corners = rng.integers(0, 2, size=(DENSE, 3)).astype(bool)  # half the points at corners
    now = np.where(corners, np.where(rng.random((DENSE, 3)) < 0.5, lo, hi), now)
    e = rng.choice([-1.0, 1.0], size=(DENSE, 2)) * (time.range_noise, time.bearing_noise)
    e = np.where(rng.random((DENSE, 2)) < 0.5, e, rng.uniform(-1, 1, (DENSE, 2)) * np.abs(e))
    rho_m, phi_m = then[:, 0] + e[:, 0], then[:, 2] + e[:, 1]
    rho, phi = now[:, 0], now[:, 2]
    u_m, w_m = law(loop, rho_m, phi_m)
    # The law's smooth part at the current state and its sign term's allowed values.
    (delta,) = bounds.delta
    shift = np.abs(rho_m - rho)  # |a(m) - a(q)| for a = r_d - rho
    assert shift.max() <= delta and shift.max() > 0.9 * delta
    s_lo, s_hi = np.sign(rho - loop.r_d - delta), np.sign(rho - loop.r_d + delta)
    smooth = loop.k1 * (rho - loop.r_d)
    assert np.all(u_m >= smooth + loop.u_LM * s_lo - bounds.du)
    assert np.all(u_m <= smooth + loop.u_LM * s_hi + bounds.du)
    w_q = loop.k2 * phi
    assert np.abs(w_m - w_q).max() <= bounds.dw and np.abs(w_m - w_q).max() > 0.9 * bounds.dw
    # Tight: the u-bound is reached too (so a bound 10 % smaller would fail the check).
    d_seen = np.abs(u_m - smooth - loop.u_LM * np.sign(rho_m - loop.r_d))
    assert d_seen.max() > 0.9 * bounds.du


class _Corners:
    """An rng whose uniform(a, b) returns a or b: measurement errors at their box's corners."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def uniform(self, a: float, b: float) -> float:
        return a if self.rng.random() < 0.5 else b


def _replay(
    monkeypatch: pytest.MonkeyPatch,
    seed: int,
    first_gap: float,
    corners: bool,
    kind: LawKind = LawKind.LOS_MEASURED,
) -> Any:
    cellmap, _ = _mission(TIME, kind)

    class Replay(sampled_replay.SampledMission):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, seed=seed, first_gap=first_gap)
            if corners:
                self.rng = _Corners(seed)  # type: ignore[assignment]

    monkeypatch.setattr(sampled_replay, "SampledMission", Replay)
    return simulate_mission(cellmap, cellmap.scenario, R_L={}, sample_dt=0.01)


def _escapes(tube: Reach, trace: Any) -> tuple[int, int]:
    """(recorded states outside their tube box, states checked) of a replay."""
    L, F = trace.leader, trace.follower
    x, y, beta = (np.asarray(c) for c in leader_frame()(*L.T, *F.T))
    rho = np.hypot(x, y)
    theta = np.arctan2(y, x)
    phi = np.angle(np.exp(1j * (np.arctan2(-y, -x) - beta)))
    outside, checked = 0, 0
    for k, t in enumerate(trace.t):
        box = tube.hull(float(t), float(t))
        if box is None:  # past the tube's end (the leader stopped)
            continue
        lo, hi = box
        centre = 0.5 * (lo[1] + hi[1])
        th = theta[k] + 2.0 * np.pi * np.round((centre - theta[k]) / (2.0 * np.pi))
        q = np.array([rho[k], th, phi[k]])
        outside += int(np.any(q < lo - REPLAY_ATOL) or np.any(q > hi + REPLAY_ATOL))
        checked += 1
    return outside, checked


@pytest.mark.parametrize(
    ("seed", "gap", "corners"),
    [(0, 1.0, False), (1, 0.3, False), (2, 0.7, True), (3, 0.05, True), (4, 1.0, True)],
)
def test_the_tube_encloses_the_sampled_replay(
    monkeypatch: pytest.MonkeyPatch, seed: int, gap: float, corners: bool
) -> None:
    tube = _tube(TIME)
    assert tube.failure is None
    trace = _replay(monkeypatch, seed, gap * TIME.sample_period, corners)
    assert any(f"seed {seed}" in e for e in trace.events)
    outside, checked = _escapes(tube, trace)
    assert outside == 0 and checked > 0.9 * trace.t.size


def test_the_tube_of_the_feed_forward_law_encloses_its_replay(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """``los``: the feed-forward also takes theta and v_L at the sample (their spread counts)."""
    tube = _tube(TIME, None, LawKind.LOS)
    assert tube.failure is None
    trace = _replay(monkeypatch, 5, 0.5 * TIME.sample_period, True, LawKind.LOS)
    outside, checked = _escapes(tube, trace)
    assert outside == 0 and checked > 0.9 * trace.t.size


def test_the_continuous_tube_does_not_enclose_the_sampled_replay(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The check above can fail: the tube of the continuous law is left by the sampled loop."""
    ct = _tube(TimeModel())
    assert ct.failure is None
    outside, checked = _escapes(ct, _replay(monkeypatch, 2, 0.7 * TIME.sample_period, True))
    assert checked > 0 and outside > 0
