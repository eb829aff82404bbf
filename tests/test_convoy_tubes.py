"""The tube proof of followers 2..N (issue 14, ``verify/mission/convoy_tubes.py``).

On the shipped hall convoy (models/data/convoy_hall_map.toml, 3 robots, one 7 m hall):

- oracles for the pieces: the world-pose composition against dense samples of its boxes, the
  sliding-mode equivalent control against the closed form rho' = -u_F cos(phi) - u_L cos(theta)
  = 0, the box distance against dense samples;
- tube soundness against simulation: the chain L -> F1 -> F2 as unicycles (Euler, 1 ms), the
  leader's inputs random or bang-bang inside the proved leader schedule, stays inside link 1's
  and link 2's tube at every step; the convoy replay of the plan stays inside every robot's
  world boxes; and a certified convoy never loses a link or collides in either;
- the verdict: certified for the shipped map, not certified with a wall moved into F2's path
  (naming robot 2 and the walls) or with gains that lose link 2.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import cast

import numpy as np
import pytest
import sympy as sp
from viscert.arithmetic.interval import Interval, NumpyIntervals
from viscert.arithmetic.interval_codegen import run
from viscert.invariance.certificate import Verdict
from viscert.mission import convoy_tubes
from viscert.mission.convoy import _actuator_check, convoy_mission
from viscert.mission.convoy_tubes import (
    ConvoyTubes,
    box_gap,
    compose,
    sliding_from,
    sliding_programs,
    step_hulls,
)
from viscert.mission.follower_tube import SCHEDULE_WINDOW, Reach
from viscert.mission.plan import MissionPlan
from viscert.mission.tune import check_mission
from viscert.models import symbols as s
from viscert.models.cellmap import CellMap, Pose
from viscert.models.errors import ParameterError
from viscert.models.map_format import load_map, parse_map
from viscert.models.numeric import (
    cartesian_to_polar,
    constraint_values,
    follower_inputs,
    leader_frame,
    scenario_vector,
)
from viscert.models.parameters import Gains, LawKind

HALL = Path(str(resources.files("viscert.models").joinpath("data/convoy_hall_map.toml")))
#: Gains of F1 and F2 (F2's leader box, F1's proved bounds over K, needs larger ones).
GAINS = (Gains(1.0, 2.0), Gains(8.0, 16.0))
#: Euler step [s] of the chain simulation; samples checked against the tubes at their times.
SIM_DT = 1e-3
DENSE = 2000


def _plan(cellmap: CellMap, gains: tuple[Gains, ...] = GAINS) -> MissionPlan:
    plan = check_mission(cellmap, gains=gains[0], R_L={})
    return convoy_mission(cellmap, plan, gains=list(gains[1:]))


@pytest.fixture(scope="module")
def cellmap() -> CellMap:
    return load_map(HALL)


@pytest.fixture(scope="module")
def plan(cellmap: CellMap) -> MissionPlan:
    return _plan(cellmap)


def _tubes(plan: MissionPlan) -> ConvoyTubes:
    assert plan.convoy is not None and plan.convoy.tubes is not None
    return plan.convoy.tubes


def test_the_shipped_hall_convoy_is_certified(plan: MissionPlan) -> None:
    tubes = _tubes(plan)
    assert tubes.verdict is Verdict.CERTIFIED, tubes.reason
    assert plan.verdict is Verdict.CERTIFIED, plan.reason
    status = {p.name: p.status for p in plan.proofs}
    assert status["convoy_tubes"] == status["convoy_links"] == "certified"
    assert [(i, j) for i, j, _ in tubes.separation] == [(0, 2), (1, 2)]
    assert min(tubes.wall_clearance) >= 0.0 and min(tubes.sight_clearance) > 0.0
    assert all(d > 0.0 for _, _, d in tubes.separation) and max(tubes.h_max) <= 0.0


def test_world_composition_holds_every_sampled_pose() -> None:
    rng = np.random.default_rng(141)
    ahead_lo = np.array([[1.0, -0.5, 0.3]])
    ahead = (ahead_lo, ahead_lo + np.array([[0.2, 0.1, 0.15]]))
    polar_lo = np.array([[1.4, 2.9, -0.1]])
    polar = (polar_lo, polar_lo + np.array([[0.2, 0.4, 0.2]]))
    lo, hi = compose(ahead, polar)
    p = ahead[0] + rng.random((DENSE, 3)) * (ahead[1] - ahead[0])
    q = polar[0] + rng.random((DENSE, 3)) * (polar[1] - polar[0])
    # independent: F = P + rho (cos, sin)(theta_P + theta), heading theta_P + beta,
    # beta = theta + pi - phi
    x = p[:, 0] + q[:, 0] * np.cos(p[:, 2] + q[:, 1])
    y = p[:, 1] + q[:, 0] * np.sin(p[:, 2] + q[:, 1])
    heading = p[:, 2] + q[:, 1] + math.pi - q[:, 2]
    got = np.column_stack([x, y, heading])
    assert np.all(got >= lo) and np.all(got <= hi)
    # and the composition inverts the model's own leader frame + polar transform
    back = np.column_stack(
        cartesian_to_polar()(*leader_frame()(*p.T, x, y, heading))  # type: ignore[misc]
    )
    back[:, 1] = np.where(back[:, 1] < 0.0, back[:, 1] + 2 * math.pi, back[:, 1])
    np.testing.assert_allclose(back, q, rtol=0.0, atol=1e-9)


def test_box_gap_is_below_every_sampled_distance() -> None:
    rng = np.random.default_rng(142)
    a_lo = rng.uniform(-2.0, 2.0, (50, 2))
    b_lo = rng.uniform(-2.0, 2.0, (50, 2))
    a = (a_lo, a_lo + rng.uniform(0.0, 1.0, (50, 2)))
    b = (b_lo, b_lo + rng.uniform(0.0, 1.0, (50, 2)))
    gap = box_gap(a, b)
    pa = a[0][:, None] + rng.random((50, 400, 2)) * (a[1] - a[0])[:, None]
    pb = b[0][:, None] + rng.random((50, 400, 2)) * (b[1] - b[0])[:, None]
    sampled = np.hypot(*(pa - pb).transpose(2, 0, 1)).min(axis=1)
    assert np.all(gap <= sampled)
    assert np.any(gap > 0.0)  # some pairs are apart: the bound is not trivially zero


@pytest.mark.parametrize("kind", [LawKind.LOS_MEASURED, LawKind.LOS])
def test_equivalent_control_keeps_the_range(kind: LawKind, cellmap: CellMap) -> None:
    """u_F of the sliding form is the speed with rho' = -u_F cos(phi) - u_L cos(theta) = 0
    (rho' of (7) in polar form), at random points."""
    programs = sliding_programs(kind)
    assert programs is not None
    rng = np.random.default_rng(143)
    n = 200
    state = np.column_stack(
        [rng.uniform(1.0, 2.0, n), rng.uniform(2.5, 3.8, n), rng.uniform(-0.4, 0.4, n)]
    )
    u_L, w_L = rng.uniform(0.0, 0.5, n), rng.uniform(-0.3, 0.3, n)
    consts = scenario_vector(cellmap.scenario)
    args = [Interval(state[:, j], state[:, j]) for j in range(3)]
    args += [Interval(u_L, u_L), Interval(w_L, w_L)]
    args += [Interval(np.full(n, c), np.full(n, c)) for c in consts]
    (u_eq, _), _ = run(programs["sliding"], NumpyIntervals, args)
    expected = -u_L * np.cos(state[:, 1]) / np.cos(state[:, 2])
    assert np.all(u_eq.lo <= expected + 1e-12) and np.all(expected - 1e-12 <= u_eq.hi)
    assert float(np.max(u_eq.hi - u_eq.lo)) < 1e-9


def _simulate(
    plan: MissionPlan, cellmap: CellMap, kind: str, seed: int, gains: tuple[Gains, ...] = GAINS
) -> dict[str, np.ndarray]:
    """L, F1, F2 as unicycles (Euler, SIM_DT); L's inputs inside the proved leader schedule,
    random or bang-bang (a corner of the window's box, switched every window)."""
    assert plan.leader_tube is not None and plan.convoy is not None
    t_end = float(_tubes(plan).tubes[0].t[-1])
    schedule = plan.leader_tube.schedule(t_end, SCHEDULE_WINDOW)
    assert schedule is not None
    rng = np.random.default_rng(seed)
    laws = [follower_inputs(cellmap.scenario.law.kind)] * 2
    scenarios = [
        dataclasses.replace(cellmap.scenario, gains=gains[0]),
        plan.convoy.links[1].cells[0].certificate.scenario,  # type: ignore[union-attr]
    ]
    vectors = [scenario_vector(sc) for sc in scenarios]
    starts = [cellmap.start_leader, cellmap.start_follower, *cellmap.convoy_starts]
    pose = [np.array([p.x, p.y, p.theta]) for p in starts]
    steps = math.ceil(t_end / SIM_DT)
    out = {"t": np.zeros(steps + 1), "poses": np.zeros((steps + 1, 3, 3))}
    out["poses"][0] = pose
    corner = rng.integers(0, 2, (len(schedule.u), 2))
    for k in range(steps):
        t = min(k * SIM_DT, t_end)
        h = min(SIM_DT, t_end - t)
        (u_lo, u_hi), (w_lo, w_hi) = schedule.at(t, t + h)
        if kind == "random":
            u, w = rng.uniform(u_lo, u_hi), rng.uniform(w_lo, w_hi)
        else:
            j = min(int(np.searchsorted(schedule.edges, t, side="right")) - 1, len(corner) - 1)
            u = (u_lo, u_hi)[corner[j, 0]]
            w = (w_lo, w_hi)[corner[j, 1]]
        inputs = [(u, w)]
        for i in (1, 2):
            x, y, beta = leader_frame()(*pose[i - 1], *pose[i])
            beta = math.remainder(float(beta), 2 * math.pi)
            uf, wf = laws[i - 1](float(x), float(y), beta, *inputs[-1], *vectors[i - 1])
            inputs.append((float(uf), float(wf)))
        for i, (ui, wi) in enumerate(inputs):
            x, y, th = pose[i]
            pose[i] = np.array([x + h * ui * math.cos(th), y + h * ui * math.sin(th), th + h * wi])
        out["t"][k + 1] = t + h
        out["poses"][k + 1] = pose
    return out


def _polar(ahead: np.ndarray, behind: np.ndarray) -> np.ndarray:
    return np.column_stack(cartesian_to_polar()(*leader_frame()(*ahead.T, *behind.T)))


def _link_polar(sim: dict[str, np.ndarray], link: int, tube: Reach) -> np.ndarray:
    """The simulated polar state of ``link``, theta on the tube's branch."""
    polar = _polar(sim["poses"][:, link - 1], sim["poses"][:, link])
    # the tube's theta is continuous from its start: the sample's branch nearest to it
    mid = np.interp(sim["t"], tube.t, 0.5 * (tube.lo[:, 1] + tube.hi[:, 1]))
    polar[:, 1] += 2 * math.pi * np.round((mid - polar[:, 1]) / (2 * math.pi))
    return polar


def _assert_inside(sim: dict[str, np.ndarray], link: int, tube: Reach) -> np.ndarray:
    """The simulated polar state of ``link`` inside the tube's hull of each step."""
    polar = _link_polar(sim, link, tube)
    step = np.clip(np.searchsorted(tube.t, sim["t"], side="right") - 1, 0, len(tube.t) - 2)
    lo, hi = step_hulls(tube)
    inside = (polar >= lo[step]) & (polar <= hi[step])
    assert inside.all(), f"link {link} leaves its tube at t = {sim['t'][~inside.all(1)][0]}"
    return polar


@pytest.mark.parametrize(("kind", "seed"), [("random", 1), ("bang-bang", 2), ("bang-bang", 3)])
def test_the_chain_stays_inside_every_links_tube(
    plan: MissionPlan, cellmap: CellMap, kind: str, seed: int
) -> None:
    sim = _simulate(plan, cellmap, kind, seed)
    tubes = _tubes(plan)
    h = constraint_values()
    for link, tube in enumerate(tubes.tubes[:2], start=1):
        poses = sim["poses"]
        polar = _link_polar(sim, link, tube)
        step = np.clip(np.searchsorted(tube.t, sim["t"], side="right") - 1, 0, len(tube.t) - 2)
        lo, hi = step_hulls(tube)
        inside = (polar >= lo[step]) & (polar <= hi[step])
        assert inside.all(), f"link {link} leaves its tube at t = {sim['t'][~inside.all(1)][0]}"
        x, y, beta = leader_frame()(*poses[:, link - 1].T, *poses[:, link].T)
        beta = np.remainder(beta + np.pi, 2 * np.pi) - np.pi
        values = np.stack(h(x, y, beta, *scenario_vector(cellmap.scenario)))
        assert float(values.max()) <= 0.0  # certified: the link never loses its view
    d = np.hypot(*(sim["poses"][:, 0, :2] - sim["poses"][:, 2, :2]).T)
    assert float(d.min()) > 2 * cellmap.r_0


#: Another start of F1 and F2 (F2 0.33 m nearer F1 than r_d, both turned) and other gains, found
#: by a seeded random audit of the sliding step: both links slide well inside the mission.
MOVED_STARTS = (Pose(3.0, 0.77, math.radians(20.0)), Pose(1.17, 0.5, math.radians(2.0)))
MOVED_GAINS = (Gains(0.8, 1.5), Gains(7.5, 14.5))


def test_after_the_proved_sliding_time_the_chain_is_on_rho_r_d_and_in_its_tubes(
    cellmap: CellMap, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The equivalent-control step on a perturbed hall convoy: each link's proved sliding time
    t_s (convoy_tubes.sliding_from) is finite and inside the mission; in the bang-bang chain
    simulation every link is within the Euler chatter of one step, (u_FM + u_L) SIM_DT, of
    rho = r_d from t_s on (t_s is no earlier than the real reaching time), and link 2, whose
    leader inputs are F1's equivalent control after F1's t_s, stays inside its tube."""
    found: list[float] = []

    def record(*args: object) -> float:
        found.append(sliding_from(*args))  # type: ignore[arg-type]
        return found[-1]

    monkeypatch.setattr(convoy_tubes, "sliding_from", record)
    moved = dataclasses.replace(
        cellmap, start_follower=MOVED_STARTS[0], convoy_starts=MOVED_STARTS[1:]
    )
    plan = _plan(moved, MOVED_GAINS)
    tubes = _tubes(plan)
    assert tubes.verdict is Verdict.CERTIFIED, tubes.reason
    t_end = float(tubes.tubes[0].t[-1])
    assert len(found) == 2 and all(0.0 < t_s < 0.5 * t_end for t_s in found), found
    sim = _simulate(plan, moved, "bang-bang", 4, MOVED_GAINS)
    r_d = moved.scenario.formation.r_d
    # speed limits of L, F1, F2 (proved: the plan is certified)
    speeds = [moved.scenario.leader.u_LM, *(moved.follower_limits(i)[0] for i in (1, 2))]
    assert plan.verdict is Verdict.CERTIFIED, plan.reason
    for link, tube in enumerate(tubes.tubes[:2], start=1):
        polar = _assert_inside(sim, link, tube)
        after = sim["t"] >= found[link - 1]
        chatter = (speeds[link - 1] + cast(float, speeds[link])) * SIM_DT  # |rho'| dt
        assert float(np.max(np.abs(polar[after, 0] - r_d))) <= chatter, link


def test_the_convoy_replay_stays_inside_every_robots_world_boxes(plan: MissionPlan) -> None:
    tubes = _tubes(plan)
    assert plan.convoy is not None and plan.convoy.replay is not None
    replay = plan.convoy.replay
    t = tubes.tubes[0].t
    keep = replay.t <= t[-1]
    step = np.clip(np.searchsorted(t, replay.t[keep], side="right") - 1, 0, len(t) - 2)
    for robot, (lo, hi) in enumerate(tubes.boxes):
        xy = replay.poses[robot][keep, :2]
        inside = (xy >= lo[step, :2]) & (xy <= hi[step, :2])
        assert inside.all(), f"robot {robot} outside its world box"
    assert not replay.problems


def test_a_wall_in_f2s_path_is_not_certified(cellmap: CellMap) -> None:
    """The hall's south wall moved up to y = 0.45 m: F2 still starts clear of it, but its
    proved boxes reach the wall, so the tube proof names robot 2 and the convoy is not
    certified."""
    cell = dataclasses.replace(cellmap.cells[0], y_min=0.45)
    tight = dataclasses.replace(cellmap, cells=(cell,))
    plan = _plan(tight)
    tubes = _tubes(plan)
    assert tubes.verdict is Verdict.UNKNOWN and "robot 2 wall clearance" in tubes.reason
    assert plan.verdict is not Verdict.CERTIFIED and "convoy_tubes" in plan.reason


def test_gains_that_lose_link_2_are_not_certified(cellmap: CellMap) -> None:
    plan = _plan(cellmap, (GAINS[0], GAINS[0]))
    assert plan.verdict is Verdict.UNKNOWN and "convoy_links" in plan.reason


def test_actuator_limits_proved_along_the_tubes(plan: MissionPlan, cellmap: CellMap) -> None:
    """F2's bound over K is far above 4 m/s, its tube-enclosed inputs are below: the limit
    holds along the mission; 3.5 m/s is below the tube's bound and fails both ways."""
    assert plan.convoy is not None
    links, tubes = plan.convoy.links, _tubes(plan)
    u_tube = tubes.inputs[0][0]
    assert cellmap.follower_limits(2) == (6.0, 6.0) and cellmap.follower_limits(1) == (3.5, 3.0)
    loose = dataclasses.replace(cellmap, convoy_limits=((4.0, 3.0),))
    assert _actuator_check(loose, links)  # over K alone: not proved
    assert u_tube < 4.0 and _actuator_check(loose, links, tubes) == []
    tight = dataclasses.replace(cellmap, convoy_limits=((3.5, 3.0),))
    assert u_tube > 3.5 and _actuator_check(tight, links, tubes)
    assert any("along the tubes" in why for why in _actuator_check(tight, links, tubes))


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("u_FM_mps", [6.0, 6.0], "a list of 1 numbers"),
        ("u_FM_mps", 6.0, "a list of 1 numbers"),
        ("w_FM_radps", [0.0], "in (0,"),
        ("w_FM_radps", [True], "a list of 1"),
        ("u_FM_mps", ["fast"], "a list of 1"),
        ("u_FM_mps", [1e400], "in (0,"),
        ("u_FM_mps", [10**400], "in (0,"),
        ("u_FM_kmh", [6.0], "the key u_FM_mps"),
    ],
    ids=["length", "scalar", "zero", "bool", "string", "inf", "huge-int", "unit"],
)
def test_bad_follower_limits_name_the_field(key: str, value: object, expected: str) -> None:
    data = tomllib.loads(HALL.read_text(encoding="utf-8"))
    del data["convoy"]["u_FM_mps"], data["convoy"]["w_FM_radps"]
    data["convoy"][key] = value
    with pytest.raises(ParameterError) as info:
        parse_map(data)
    assert info.value.field == f"convoy.{key}" and expected in str(info.value)


def test_follower_limits_need_a_convoy() -> None:
    data = tomllib.loads(HALL.read_text(encoding="utf-8"))
    data["convoy"] = {"followers": 1, "u_FM_mps": [6.0]}
    with pytest.raises(ParameterError) as info:
        parse_map(data)
    assert info.value.field == "convoy.u_FM_mps"
    del data["convoy"]  # without: every follower has F1's limits
    assert parse_map(data).follower_limits(1) == (3.5, 3.0)


def test_cli_refuses_bad_limits_and_writes_nothing(tmp_path: Path, capsys) -> None:
    import viscert.cli.main as cli

    text = HALL.read_text(encoding="utf-8").replace("u_FM_mps = [6.0]", "u_FM_mps = [-6.0]")
    path = tmp_path / "m.toml"
    path.write_text(text, encoding="utf-8")
    argv = ["check-mission", "--map", str(path), "--out", str(tmp_path / "o"), "--json"]
    assert cli.main([*argv, "--k1", "1", "8", "--k2", "2", "16"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("viscert: error: convoy.u_FM_mps")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("part", ["u_F", "w_F"])
def test_no_sliding_step_when_an_input_is_not_affine_in_the_sign(monkeypatch, part) -> None:
    """The equivalent control stands for the Filippov velocity only when rho', u_F and w_F are
    affine in sign(r_d - rho): a law whose u_F (or w_F) has sign^2 * rho gets no sliding step
    (the Filippov hull throughout), while the los laws keep theirs."""
    kind = LawKind.LOS
    assert convoy_tubes.sliding_programs.__wrapped__(kind) is not None
    loop = convoy_tubes.polar_closed_loop(kind)
    switch = sp.sign(s.r_d - s.rho)
    bent = dataclasses.replace(loop, **{part: getattr(loop, part) + switch**2 * s.rho})
    monkeypatch.setattr(convoy_tubes, "polar_closed_loop", lambda _kind: bent)
    assert convoy_tubes.sliding_programs.__wrapped__(kind) is None
