"""Convoy missions (issue 14): ``check-mission`` on a small straight convoy map of 3 robots.

- link 2 is certified in every cell for exactly the leader box link 1 proves for F1, and the
  JSON names every link while the top-level fields stay link 1's;
- the chain of length 2 reproduces today's two-robot mission: the same map without
  ``[convoy]`` gives link 1's JSON, key for key, and convoy_mission leaves it untouched;
- the whole-convoy replay checks every link, every pair (non-consecutive too) and the walls;
- evidence: the certified chain of every cell, simulated as N unicycles under independent
  random and bang-bang leader inputs, never loses a link's view (the simulation of
  tests/test_chain.py), and the same simulation does see a link lost with gains that the
  convoy certification refuses;
- the verdict rests on every proof: this convoy is CERTIFIED only with the tube proof of F2
  (tests/test_convoy_tubes.py tries to break it).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import test_chain as chain_sim  # the chain simulation (a module: its tests are not re-collected)
import viscert.cli.main as cli
from test_convoy_map import convoy
from viscert.invariance.certificate import Verdict
from viscert.mission.convoy import convoy_mission
from viscert.mission.plan import MissionPlan, plan_json
from viscert.mission.tune import check_mission
from viscert.models.cellmap import CellMap
from viscert.models.map_format import parse_map
from viscert.models.parameters import Gains

#: Gains of F1 and F2: F2's leader box is F1's proved input bounds, much larger than L's, so
#: it needs larger gains (inputs here; the verdicts are computed).
GAINS = (Gains(1.0, 2.0), Gains(8.0, 16.0))
#: Keys of the JSON that a convoy changes at the top level (the rest is link 1's, unchanged).
CONVOY_KEYS = {"convoy", "verdict", "reason", "proofs", "map"}


def straight_map(*, followers: int = 2) -> dict:
    """One 7 m hall, no corner, no actuator limits: L, F1, F2 start 1.5 m apart."""
    data = convoy()
    data["workspace"].update(x_max_m=7.0, y_max_m=3.0, y_min_m=0.0)
    data["cells"] = [
        {"name": "hall", "x_min_m": 0.0, "x_max_m": 7.0, "y_min_m": 0.0, "y_max_m": 3.0}
    ]
    data["plan"].update(sequence=["hall"], goal_side="east")
    data["start"]["leader"].update(x_m=4.5)
    data["start"]["follower"].update(x_m=3.0)
    data["convoy"]["start"][0].update(x_m=1.5)
    for key in ("u_FM_mps", "w_FM_radps"):
        del data["follower"][key]
    if followers == 1:
        del data["convoy"]
    return data


def _check(cellmap: CellMap, gains: tuple[Gains, ...]) -> MissionPlan:
    plan = check_mission(cellmap, gains=gains[0], R_L={})
    return convoy_mission(cellmap, plan, gains=list(gains[1:]))


@pytest.fixture(scope="module")
def cellmap() -> CellMap:
    return parse_map(straight_map())


@pytest.fixture(scope="module")
def plan(cellmap: CellMap) -> MissionPlan:
    return _check(cellmap, GAINS)


def test_every_link_is_certified_with_the_bounds_handed_down(plan: MissionPlan) -> None:
    convoy = plan.convoy
    assert convoy is not None and convoy.followers == 2
    first, second = convoy.links
    assert first.certified and second.certified
    for c1, c2 in zip(first.cells, second.cells, strict=True):
        assert c1.handed_down is not None and c1.handed_down.proved
        assert c2.leader == c1.handed_down.leader_bounds()  # exactly what link 1 proves
        assert c2.certificate is not None and c2.certificate.scenario.gains == GAINS[1]
        assert c1.leader is not None and c2.leader is not None
        assert c2.leader.u_LM > c1.leader.u_LM  # the bounds grow down the chain
    data = plan_json(plan)
    assert [link["index"] for link in data["convoy"]["links"]] == [1, 2]
    assert data["k1"] == GAINS[0].k1 and data["k2"] == GAINS[0].k2  # top level: link 1
    assert data["convoy"]["links"][1]["gains"]["k1"] == GAINS[1].k1


def test_the_replay_checks_every_link_and_every_pair(plan: MissionPlan) -> None:
    rep = plan.convoy.replay if plan.convoy else None
    assert rep is not None and not rep.problems
    assert len(rep.max_h) == 2 and all(h < 0.0 for h in rep.max_h)
    assert {(i, j) for i, j, _ in rep.separation} == {(0, 1), (0, 2), (1, 2)}
    assert all(d >= 2 * plan.scenario.formation.r_0 for _, _, d in rep.separation)
    assert len(rep.poses) == 3 and rep.poses[2].shape == rep.poses[0].shape
    assert rep.poses[2][-1, 0] > rep.poses[2][0, 0] + 1.0  # F2 moved along behind F1


def test_the_verdict_rests_on_every_proof(plan: MissionPlan) -> None:
    assert plan.convoy is not None
    status = {p.name: p.status for p in plan.proofs}
    assert status["convoy_links"] == status["convoy_replay"] == "certified"
    assert status["convoy_tubes"] == status["convoy_turns"] == "certified"
    assert plan.verdict is Verdict.CERTIFIED and "by the tubes of every robot" in plan.reason


def test_the_chain_of_two_is_todays_mission(plan: MissionPlan) -> None:
    today = check_mission(parse_map(straight_map(followers=1)), gains=GAINS[0], R_L={})
    assert convoy_mission(parse_map(straight_map(followers=1)), today) is today
    two, three = plan_json(today), plan_json(plan)
    assert "convoy" not in two
    assert {k: v for k, v in two.items() if k not in CONVOY_KEYS} == {
        k: v for k, v in three.items() if k not in CONVOY_KEYS
    }
    assert two["verdict"] == "certified"
    assert three["convoy"]["links"][0]["verdict"] == "certified"


@pytest.mark.parametrize("kind", ["random", "bang-bang"])
def test_certified_cells_never_lose_a_link_in_simulation(plan: MissionPlan, kind: str) -> None:
    assert plan.convoy is not None
    first, second = plan.convoy.links
    for c1, c2 in zip(first.cells, second.cells, strict=True):
        assert c1.certificate is not None and c2.certificate is not None
        scs = [c1.certificate.scenario, c2.certificate.scenario]
        worst_h, inputs = chain_sim.simulate_chain(scs, kind, seed=14 if kind == "random" else 15)
        assert worst_h <= chain_sim.SIM_TOL
        for cell, (u_F, w_F) in zip((c1, c2), inputs, strict=True):
            down = cell.handed_down
            assert down is not None and down.u_max is not None and down.u_min is not None
            assert down.w_max is not None
            assert u_F.max() <= down.u_max + chain_sim.EVAL_ATOL
            assert u_F.min() >= down.u_min - chain_sim.EVAL_ATOL
            assert abs(w_F).max() <= down.w_max + chain_sim.EVAL_ATOL


def test_weak_gains_for_f2_are_refused_and_the_simulation_sees_why(
    cellmap: CellMap, plan: MissionPlan
) -> None:
    """The oracle can fail: F2 with F1's gains is not certified for the box F1 hands down
    (UNKNOWN, naming the link and cell), and the same simulation loses link 2's view."""
    from viscert.mission.convoy import convoy_links

    links = convoy_links(cellmap, plan, gains=[GAINS[0]])
    bad = links[1].cells[0]
    assert bad.verdict is Verdict.REFUTED and bad.face() is not None
    assert plan.convoy is not None
    c1 = plan.convoy.links[0].cells[0]
    assert c1.certificate is not None and bad.certificate is not None
    worst_h, _ = chain_sim.simulate_chain(
        [c1.certificate.scenario, bad.certificate.scenario], "bang-bang", seed=1
    )
    assert worst_h > chain_sim.SIM_TOL


def test_cli_check_mission_names_every_link(tmp_path: Path, capsys) -> None:
    path = tmp_path / "m.toml"
    path.write_text(_toml(straight_map()), encoding="utf-8")
    argv = ["check-mission", "--map", str(path), "--out", str(tmp_path), "--json"]
    assert cli.main([*argv, "--k1", "1", "2", "3", "--k2", "2"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("viscert: error: --k1:")
    assert not (tmp_path / "certified_params.json").exists()
    code = cli.main([*argv, "--k1", "1", "8", "--k2", "2", "16"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["verdict"] == "certified"
    assert data["convoy"]["tubes"]["verdict"] == "certified"
    assert [link["gains"]["k1"] for link in data["convoy"]["links"]] == [1.0, 8.0]
    assert data == json.loads((tmp_path / "certified_params.json").read_text(encoding="utf-8"))
    yaml = (tmp_path / "certified_params.yaml").read_text(encoding="utf-8")
    assert "convoy_k1: [1.0, 8.0]" in yaml


@pytest.mark.parametrize("command", ["check-mission", "tune"])
def test_a_sampled_convoy_is_refused_naming_the_key(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Links 2..N are certified in continuous time: a time model is exit 2, nothing written."""
    path = tmp_path / "m.toml"
    path.write_text(_toml(straight_map()), encoding="utf-8")
    argv = [command, "--map", str(path), "--out", str(tmp_path), "--sample-period", "0.02"]
    if command == "check-mission":
        argv += ["--k1", "1", "--k2", "2"]
    assert cli.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("viscert: error: convoy.followers")
    assert not list(tmp_path.glob("certified_params.*"))


def _toml(data: dict) -> str:
    """A small TOML writer for these maps (tables, arrays of tables, scalars, string lists)."""

    def value(v: object) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines: list[str] = []

    def table(prefix: str, body: dict) -> None:
        for k, v in body.items():
            if not isinstance(v, dict) and not (
                isinstance(v, list) and v and isinstance(v[0], dict)
            ):
                lines.append(f"{k} = {value(v)}")
        for k, v in body.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                lines.append(f"[{name}]")
                table(name, v)
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                for item in v:
                    lines.append(f"[[{name}]]")
                    table(name, item)

    table("", data)
    return "\n".join(lines) + "\n"


def test_toml_writer_round_trips() -> None:
    import tomllib

    assert tomllib.loads(_toml(straight_map())) == straight_map()
    assert dataclasses.is_dataclass(parse_map(tomllib.loads(_toml(straight_map()))))


def test_report_draws_every_robot_and_every_link(
    cellmap: CellMap, plan: MissionPlan, tmp_path: Path
) -> None:
    from viscert.report.convoy_report import link_constraints
    from viscert.report.mission_report import text_tables, write_report

    written = {p.name for p in write_report(plan, cellmap, tmp_path / "r")}
    assert {"convoy_paths.png", "convoy_constraints.png", "report.md"} <= written
    md = (tmp_path / "r" / "report.md").read_text(encoding="utf-8")
    assert "## Convoy" in md and "![convoy paths](convoy_paths.png)" in md
    text = text_tables(plan)
    rows = [line.split() for line in text.splitlines() if line.startswith(("1 ", "2 "))]
    assert [r[0] for r in rows if r[1] == "hall"] == ["1", "2"]  # one row per link and cell
    curves = link_constraints(plan, cellmap)
    assert plan.convoy is not None and plan.convoy.replay is not None
    assert [float(c.max()) for c in curves] == pytest.approx(list(plan.convoy.replay.max_h))
