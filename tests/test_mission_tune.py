"""Per-cell mission certification (issue 6): the default plan is certified and its replay is
safe; deliberately bad parameters are flagged by the certifier and fail visibly in simulation.

Written for the paper's law (LOS oracles: k2 > w_LM / alpha, the radii and offsets derived for
it), so the built-in map is used with ``law = los`` (:func:`paper_law.paper_map`); the same
map under its own law, los-measured, is tests/test_measured_map.py's."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import pytest
from paper_law import paper_map, paper_map_text
from viscert.cli.main import main
from viscert.invariance.certificate import Verdict
from viscert.mission.plan import MissionPlan, plan_json
from viscert.mission.simulation import simulate_mission
from viscert.mission.tune import (
    LEADER_MARGIN,
    SAMPLE_DT,
    check_mission,
    leader_rates,
    replay_problems,
    tune_mission,
)
from viscert.mission.turns import SOURCE_MAP, SOURCE_NONE, SOURCE_PROVED, corner_geometry
from viscert.models.map_format import default_map_text
from viscert.models.parameters import Gains
from viscert.report.params_files import (
    JSON_NAME,
    YAML_NAME,
    dumps_json,
    dumps_ros_yaml,
    ros_parameters,
    write_params,
)

#: k2 below the closed-form floor w_LM / alpha of the LOS side faces, for every cell.
BAD_K2 = 0.1
#: Factor taking R_L well beyond the sound interval's upper end (L then meets the outer wall;
#: just above it the replay is still clear: the interval is conservative for the proved Y).
BAD_R_L_FACTOR = 1.25
#: A stated follower-offset bound [m] for the default corner (feasible up to ~0.49 m).
STATED_Y = 0.35
TURN_KEYS = ("R_Fw", "R_L_min", "R_L_max", "R_L")
CELL_KEYS = ("k1", "k2", "w_LM", "verdict")


DIGEST = "sha256:" + hashlib.sha256(default_map_text().encode("utf-8")).hexdigest()


@pytest.fixture(scope="session")
def plan(shared_result) -> MissionPlan:
    """The tuned plan of the paper-law map, computed once per run for every worker (a
    session fixture, not a module one, so that this file's tests, ~10 s each, spread over
    the workers: tests/conftest.py)."""
    return shared_result(
        f"tune_mission(paper_map(), map_digest={DIGEST!r})",
        lambda: tune_mission(paper_map(), map_digest=DIGEST),
    )


def test_default_plan_is_certified(plan: MissionPlan) -> None:
    assert plan.verdict is Verdict.CERTIFIED, plan.reason
    assert all(c.verdict is Verdict.CERTIFIED for c in plan.cells)
    assert all(t.safe for t in plan.turns) and len(plan.turns) == 1
    assert plan.margin < 0.0
    turn = plan.turns[0]
    iv = turn.interval
    assert turn.R_L is not None and iv.R_L_min is not None and iv.R_L_max is not None
    assert iv.R_L_min <= turn.R_L <= iv.R_L_max


def test_replay_with_certified_parameters_is_safe(plan: MissionPlan) -> None:
    m, tr = paper_map(), plan.trace
    assert tr.reached_goal
    assert tr.max_h <= 0.0
    assert tr.min_wall_clearance >= 0.0
    assert tr.min_separation >= 2 * m.r_0
    assert not tr.occluded
    assert plan.replay_problems == ()


def test_cell_bounds_cover_the_leader_and_include_the_turn(plan: MissionPlan) -> None:
    """Every sampled leader rate lies under its cell's proved bound (the leader tube; no
    sampling margin is used); arcs give u_L / R_L exactly."""
    m = paper_map()
    assert plan.turns[0].R_L is not None
    arc = m.u_L / plan.turns[0].R_L
    assert plan.leader_tube is not None and plan.leader_tube.failure is None
    sources = leader_rates(plan.trace, m, plan.R_L, plan.leader_tube)
    for cell, src in zip(plan.cells, sources, strict=True):
        assert "field_bound" not in src  # the sampled x LEADER_MARGIN fallback is not used
        assert src["field_proved"] >= src["field_sampled"] > 0.0
        assert cell.w_LM >= arc
        assert cell.w_LM == max(v for k, v in src.items() if k != "field_sampled")
    assert max(c.w_LM for c in plan.cells) >= plan.trace.max_leader_turn_rate
    fallback = leader_rates(plan.trace, m, plan.R_L)  # without the tube: the stated margin
    assert all(f["field_bound"] == LEADER_MARGIN * f["field_sampled"] for f in fallback)
    # the worst cell's region is the intersection: its k2_min is the largest
    regions = [c.region for c in plan.cells if c.region is not None]
    assert len(regions) == len(plan.cells)  # every cell of a certified plan has its region
    worst = max(plan.cells, key=lambda c: c.w_LM).region
    assert worst is not None
    k2_mins = [r.k2_min for r in regions if r.k2_min is not None]
    assert len(k2_mins) == len(regions)
    assert worst.k2_min == max(k2_mins)
    # oracle: LOS side faces need k2 > w_LM / alpha (closed form of DESIGN.md)
    alpha = m.scenario.sensor.alpha
    for c in plan.cells:
        assert c.region is not None
        assert c.region.k2_min_lower == pytest.approx(c.w_LM / alpha, rel=1e-3)
        assert plan.k2 > c.w_LM / alpha


def test_gains_below_the_region_are_refuted_and_fail_in_simulation(plan: MissionPlan) -> None:
    m = paper_map()
    alpha = m.scenario.sensor.alpha
    assert min(c.w_LM for c in plan.cells) / alpha > BAD_K2
    bad = check_mission(m, gains=Gains(plan.k1, BAD_K2), R_L=plan.R_L)
    assert bad.verdict is Verdict.REFUTED
    assert all(c.verdict is Verdict.REFUTED for c in bad.cells)
    assert bad.trace.max_h > 0.0  # L leaves the cone of view
    assert any("h_k" in p for p in bad.replay_problems)
    # The whole-mission tube check cannot prove what the replay refutes.
    assert bad.clearance is not None and bad.clearance.verdict is not Verdict.CERTIFIED
    assert bad.clearance.h_max >= bad.trace.max_h


def test_turn_radius_outside_the_interval_is_flagged_and_collides(plan: MissionPlan) -> None:
    m = paper_map()
    assert plan.turns[0].interval.R_L_max is not None
    R_L = {0: BAD_R_L_FACTOR * plan.turns[0].interval.R_L_max}
    bad = check_mission(m, gains=Gains(plan.k1, plan.k2), R_L=R_L)
    assert bad.verdict is Verdict.REFUTED
    assert not bad.turns[0].safe and "outside the safe interval" in bad.reason
    assert bad.trace.min_wall_clearance < 0.0  # L meets the outer wall of the shaft
    assert any("collision" in p for p in bad.replay_problems)
    # The whole-mission tube check cannot prove what the replay refutes.
    assert bad.clearance is not None and bad.clearance.verdict is not Verdict.CERTIFIED
    walls = min(bad.clearance.leader_clearance, bad.clearance.follower_clearance)
    assert walls <= bad.trace.min_wall_clearance < 0.0


def test_json_keys_per_turn_and_cell(plan: MissionPlan) -> None:
    data = json.loads(dumps_json(plan_json(plan)))
    assert data["verdict"] == "certified"
    for turn in data["turns"]:
        assert all(isinstance(turn[k], float) for k in TURN_KEYS)
    for cell in data["cells"]:
        assert all(k in cell for k in CELL_KEYS)
        assert cell["verdict"] == "certified"
    assert data["R_L"] == {"0": plan.turns[0].R_L}
    # schema_version (every viscert JSON) beside the older format_version, both the int 1.
    assert [type(data[k]) for k in ("schema_version", "format_version")] == [int, int]
    assert data["schema_version"] == data["format_version"] == 1


def test_ros_yaml_is_flat_and_typed(plan: MissionPlan) -> None:
    text = dumps_ros_yaml(ros_parameters(plan))
    lines = text.splitlines()
    assert lines[:2] == ["viscert_follower:", "  ros__parameters:"]
    values = dict(line.strip().split(": ", 1) for line in lines[2:])
    assert float(values["k1"]) == plan.k1 and "." in values["k1"]
    assert values["certified"] == "true"
    assert values["law"] == '"los"'
    r_l = json.loads(values["turn_R_L"])
    assert r_l == [plan.turns[0].R_L]
    assert all(":" not in v or v.startswith('"') for v in values.values())  # flat


def test_bad_follower_offset_is_a_parameter_error() -> None:
    from viscert.models.errors import ParameterError

    with pytest.raises(ParameterError, match="follower_offset"):
        tune_mission(paper_map(), follower_offset=-1.0)
    with pytest.raises(ParameterError, match="follower_offset"):
        tune_mission(paper_map(), follower_offset=math.nan)


def test_cli_default_map_json_and_byte_identical_files(
    plan: MissionPlan, tmp_path: Path, capsys
) -> None:
    """One CLI run; its files equal those written from the fixture's independent computation."""
    code = main(["tune", "--map", "--law", "los", "--json", "--out", str(tmp_path / "a")])
    captured = capsys.readouterr()
    assert code == 0
    assert captured.err == ""  # no progress lines with --json
    data = json.loads(captured.out)
    assert data == json.loads((tmp_path / "a" / JSON_NAME).read_text(encoding="utf-8"))
    assert {"R_Fw", "R_L_min", "R_L_max", "R_L"} <= set(data["turns"][0])
    assert all({"k1", "k2", "w_LM", "verdict"} <= set(c) for c in data["cells"])
    write_params(plan, tmp_path / "b")
    for name in (JSON_NAME, YAML_NAME):
        first, second = ((tmp_path / d / name).read_bytes() for d in ("a", "b"))
        assert first == second


def test_offset_is_proved_without_an_assumption(plan: MissionPlan) -> None:
    """The default map states no Y: the corner's Y is the bound proved by reachability, the
    replay's offset lies under it, and it leaves the corner feasible."""
    m, turn = paper_map(), plan.turns[0]
    assert m.follower_offset is None
    assert turn.offset_source == SOURCE_PROVED
    assert turn.proved_offset is not None
    assert turn.interval.geometry.offset == turn.proved_offset
    assert turn.replay_offset is not None and turn.replay_offset <= turn.proved_offset
    assert turn.proved_offset < turn.interval.geometry.width / 2
    assert "proved by box reachability" in plan.reason
    data = plan_json(plan)["turns"][0]
    assert data["follower_offset_source"] == SOURCE_PROVED
    assert data["follower_offset_proved"] == turn.proved_offset
    assert data["follower_offset_measured"] == turn.replay_offset


def test_plan_is_certified_only_under_the_stated_offset(plan: MissionPlan) -> None:
    """A stated Y (map key) wins over the proof, is named in the verdict, and the proof is
    still reported beside it."""
    import dataclasses

    m = dataclasses.replace(paper_map(), follower_offset=STATED_Y)
    stated = check_mission(m, gains=Gains(plan.k1, plan.k2), R_L=plan.R_L)
    turn = stated.turns[0]
    assert stated.verdict is Verdict.CERTIFIED, stated.reason
    assert turn.offset_source == SOURCE_MAP and turn.interval.geometry.offset == STATED_Y
    assert f"certified under the stated follower-offset bound Y <= {STATED_Y:g} m" in stated.reason
    assert turn.proved_offset == plan.turns[0].proved_offset
    assert plan_json(stated)["turns"][0]["follower_offset_source"] == "assumed (map)"


def test_without_a_bound_the_turn_is_infeasible(
    plan: MissionPlan, monkeypatch: pytest.MonkeyPatch
) -> None:
    """No stated Y and no proof (F anywhere in the cell): no safe R_L, exit 1, with the hint."""
    import viscert.mission.tune as mission_tune
    from viscert.mission.turns import OffsetProof

    monkeypatch.setattr(
        mission_tune,
        "prove_offsets",
        lambda cellmap, *_a, **_k: {0: OffsetProof(None, "disabled by the test")},
    )
    bad = check_mission(paper_map(), gains=Gains(plan.k1, plan.k2), R_L=plan.R_L)
    turn = bad.turns[0]
    assert bad.verdict is Verdict.REFUTED and turn.offset_source == SOURCE_NONE
    assert not turn.feasible and turn.interval.feasible_offset is not None
    assert plan.turns[0].proved_offset is not None
    assert plan.turns[0].proved_offset < turn.interval.feasible_offset  # the proof has room
    assert f"Y <= {turn.interval.feasible_offset:.4g} m" in bad.reason


def test_replay_beyond_the_stated_offset_refutes(plan: MissionPlan) -> None:
    measured = plan.turns[0].replay_offset
    assert measured is not None
    bad = check_mission(
        paper_map(), gains=Gains(plan.k1, plan.k2), R_L=plan.R_L, follower_offset=measured / 2
    )
    assert bad.turns[0].offset_source == "assumed (--follower-offset)"
    assert bad.verdict is Verdict.REFUTED and bad.reason.startswith("assumption violated")


def test_turn_model_is_the_geometry_the_leader_flies(plan: MissionPlan) -> None:
    """The mission's interval is for L starting its arc where it does: at the exit event,
    handover d before the model's face x = 0 (the near wall of the inflated next cell); at both
    ends of the interval the simulated mission clears the walls. (The old model put the arc
    start at the face: d = 0, off by r_0 + EXIT_CAPTURE.) Since issue 14, F need not have
    crossed that face at E: the lower end is the clearance of F's whole path, tractrix
    included, and the simulated mission (which runs the real law, not the trailer) is clear."""
    from viscert.models.turning import turn_margins

    m = paper_map()
    geom = plan.turns[0].interval.geometry
    assert geom == corner_geometry(m, 0, plan.turns[0].proved_offset)
    face = m.exit_face(0)
    (mx, my), (nx, ny) = face.midpoint, face.normal

    def along(p) -> float:  # signed distance past the model's face x = 0
        return nx * (p[0] - mx) + ny * (p[1] - my) - m.r_0

    iv = plan.turns[0].interval
    assert iv.R_L_min is not None and iv.R_L_max is not None
    for R in (iv.R_L_min, iv.R_L_max):
        scenario = plan.scenario
        tr = simulate_mission(m, scenario, R_L={0: R}, sample_dt=SAMPLE_DT)
        assert tr.min_wall_clearance >= 0.0 and tr.reached_goal
        start = next(i for i, u in enumerate(tr.leader_inputs[:, 0]) if u == 0.0)
        assert along(tr.leader[start]) == pytest.approx(-geom.handover, abs=1e-6)
        assert any("at E" in e for e in tr.events)  # L did fly the arc to E
        assert turn_margins(geom, R).worst >= -1e-12  # R_L_max: the outer wall's bisection end


def test_replay_respects_the_actuator_limits(plan: MissionPlan) -> None:
    import dataclasses

    m = paper_map()
    assert m.u_FM is not None and m.w_FM is not None and plan.eps_r is not None
    assert plan.trace.max_follower_speed <= m.u_FM
    assert plan.trace.max_follower_turn_rate <= m.w_FM
    tight = dataclasses.replace(m, u_FM=plan.trace.max_follower_speed / 2)
    problems = replay_problems(plan.trace, tight, list(plan.cells), list(plan.turns))
    assert any("actuator limit" in p for p in problems)


def test_report_shows_the_offset_tube(plan: MissionPlan, tmp_path: Path) -> None:
    """The report draws the proved |y_F| bound (it is the tube's, at the corner's event)."""
    from viscert.report.mission_report import OFFSET_STEM, write_report

    written = write_report(plan, paper_map(), tmp_path)
    assert tmp_path / f"{OFFSET_STEM}.png" in written
    assert f"![offset]({OFFSET_STEM}.png)" in (tmp_path / "report.md").read_text(encoding="utf-8")
    tube = plan.offset_tube
    assert tube is not None and tube.failure is None
    bound = tube.lateral_bound(tube.t[-1], tube.t[-1])
    assert bound is not None and plan.turns[0].proved_offset is not None
    assert bound <= plan.turns[0].proved_offset


def test_given_gains_beyond_the_actuator_limit_are_refuted_over_K(plan: MissionPlan) -> None:
    """check_mission proves the actuator limits over K (not only in the replay): with
    u_FM below max u_F = k1 (L_s - r_d) + u_LM (at the corner of K) the plan is refuted."""
    import dataclasses

    m = paper_map()
    sc = plan.scenario
    peak = plan.k1 * (sc.sensor.L_s - sc.formation.r_d) + sc.leader.u_LM  # closed form over K
    assert all(a.verdict is Verdict.CERTIFIED for a in plan.actuators) and len(plan.actuators) == 4
    tight = dataclasses.replace(m, u_FM=0.9 * peak)
    bad = check_mission(tight, gains=Gains(plan.k1, plan.k2), R_L=plan.R_L)
    assert bad.verdict is Verdict.REFUTED
    assert bad.reason.startswith(f"actuator limit +u_F <= {0.9 * peak:g} over K: refuted")
    loose = dataclasses.replace(m, u_FM=1.01 * peak)
    ok = check_mission(loose, gains=Gains(plan.k1, plan.k2), R_L=plan.R_L)
    assert ok.verdict is Verdict.CERTIFIED, ok.reason


def test_without_the_leader_tube_the_sampled_margin_is_stated(
    plan: MissionPlan, monkeypatch: pytest.MonkeyPatch
) -> None:
    """If the leader tube fails, the per-cell rates fall back to sampled x LEADER_MARGIN and
    the verdict says so (never silently); the offset proof then uses the sampled schedule."""
    import viscert.mission.tune as mission_tune
    from viscert.mission.leader_tube import LeaderTube

    assert "leader rates proved (leader tube)" in plan.reason
    failed = LeaderTube((), {}, "disabled by the test")
    monkeypatch.setattr(mission_tune, "_cached_tube", lambda *_a: failed)
    fallback = check_mission(paper_map(), gains=Gains(plan.k1, plan.k2), R_L=plan.R_L)
    assert f"sampled x {LEADER_MARGIN:g} (stated margin" in fallback.reason
    assert all("field_bound" in c.w_sources for c in fallback.cells)
    turn = fallback.turns[0]
    assert "sampled" in turn.proved_offset_reason
    assert turn.proved_offset is not None and turn.replay_offset is not None
    assert turn.replay_offset <= turn.proved_offset


def test_replay_cut_short_is_unknown_with_its_reason(
    plan: MissionPlan, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Certified parameters whose replay runs out of budget: UNKNOWN saying so, never BUG."""
    import viscert.mission.simulation as simulation
    from viscert.invariance.budget import Budget

    full = simulation.simulate_mission
    tiny = Budget(max_steps=30, max_seconds=60.0)
    monkeypatch.setattr(
        simulation, "simulate_mission", lambda *a, **k: full(*a, **{**k, "budget": tiny})
    )
    cut = check_mission(paper_map(), gains=Gains(plan.k1, plan.k2), R_L=plan.R_L)
    assert cut.verdict is Verdict.UNKNOWN
    assert "ended before the goal" in cut.reason and "cut short: steps" in cut.reason
    assert "BUG" not in cut.reason and cut.replay_problems == ()
    assert cut.replay["outcome"] == "cut short: steps" and not cut.replay["reached_goal"]


def test_cli_check_mission_certifies_the_tuned_parameters(
    plan: MissionPlan, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``viscert check-mission`` with the tuned gains and radius: exit 0, the same plan JSON
    keys, the given parameters echoed; bad inputs exit 2 with one line and write nothing."""
    paper = tmp_path / "paper_map.toml"
    paper.write_text(paper_map_text(), encoding="utf-8")
    args = ["check-mission", "--map", str(paper), "--k1", repr(plan.k1), "--k2", repr(plan.k2)]
    args += ["--json"]
    code = main([*args, "--R-L", repr(plan.R_L[0]), "--out", str(tmp_path / "ok")])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["verdict"] == "certified"
    assert (data["k1"], data["k2"], data["R_L"]) == (plan.k1, plan.k2, {"0": plan.R_L[0]})
    assert data["clearance_proof"]["verdict"] == "certified"
    for bad, word in (([], "--R-L"), (["--R-L", "3", "4"], "--R-L"), (["--R-L", "-3"], "R_L")):
        assert main([*args, *bad, "--out", str(tmp_path / "bad")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and word in err
    assert main(["check-mission", "--k1", "0", "--k2", "1", "--R-L", "3"]) == 2
    assert "k1" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
