"""The map key ``[follower] footprint_vertices_m`` (issue 14): a footprint map's cells, start
check, replay and tubes use the polygon, never the paper's triangle.

Oracles: the paper's triangle given as the footprint reproduces the plan without one; a thin
polygon the replay leaves (L stays in the triangle) is caught by the replay and the tubes,
with the replay's edge values checked against a point-in-polygon test computed here from the
global poses; every bad key exits 2 naming it, nothing written.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from viscert.cli.main import build_parser, main
from viscert.invariance.certificate import Verdict
from viscert.mission.clearance import prove_clearance
from viscert.mission.leader_tube import leader_tube
from viscert.mission.plan import plan_json
from viscert.mission.simulation import simulate_mission
from viscert.mission.tune import LEADER_MARGIN, SAMPLE_DT, check_mission
from viscert.mission.turns import follower_tube
from viscert.models.cellmap import CellMap
from viscert.models.footprint import paper_triangle
from viscert.models.map_format import parse_map
from viscert.models.parameters import Gains

#: The gains of the paper's law (``los``) this small map is certified with (test_mission_tube).
GAINS = Gains(1.0, 1.14592)
#: A rectangle in front of F holding L's start and the desired position (1.5, 0) but not the
#: replay's largest lateral offset of L (~0.058 m at t ~ 1 s): L leaves it, not the triangle.
THIN = [[1.0, -0.2], [3.5, -0.2], [3.5, 0.04], [1.0, 0.04]]
#: Agreement of the two runs' floats (the faces of the triangle's float vertices are the
#: triangle's to rounding).
SAME_RTOL = 1e-9
FOOTPRINT_LINE = re.compile(r"^footprint_vertices_m = .*$", re.MULTILINE)


def _example_text() -> str:
    return resources.files("viscert.models").joinpath("data/footprint_map.toml").read_text("utf-8")


def _with_footprint(vertices: object, law: str = "los") -> str:
    """The example map with another footprint line (None: no footprint) and law."""
    line = "" if vertices is None else f"footprint_vertices_m = {vertices}"
    text = FOOTPRINT_LINE.sub(line, _example_text(), count=1)
    return text.replace('law = "los-measured"', f'law = "{law}"', 1)


def _map(vertices: object) -> CellMap:
    return parse_map(tomllib.loads(_with_footprint(vertices)))


def _triangle() -> str:
    """The paper's K of the map's sensor (alpha = 30 deg, L_s = 4 m) as a vertex list."""
    tri = paper_triangle(math.radians(30.0), 4.0)
    return "[" + ", ".join(f"[{x!r}, {y!r}]" for x, y in tri.vertices) + "]"


def test_example_map_has_its_footprint() -> None:
    cellmap = parse_map(tomllib.loads(_example_text()))
    assert cellmap.scenario.footprint is not None
    assert cellmap.scenario.footprint.to_json() == [
        [0.5, -0.25],
        [4.0, -2.0],
        [4.0, 2.0],
        [0.5, 0.25],
    ]


@pytest.fixture(scope="module")
def plans():
    """check-mission of the small map without a footprint and with the triangle as one."""
    return tuple(
        plan_json(check_mission(_map(v), gains=GAINS, R_L={})) for v in (None, _triangle())
    )


def test_the_triangle_as_footprint_gives_the_plan_without_one(plans) -> None:
    plain, tri = plans
    assert plain["verdict"] == tri["verdict"] == Verdict.CERTIFIED.value, (
        plain["reason"],
        tri["reason"],
    )
    assert plain["footprint"] is None
    assert tri["footprint"] == [list(v) for v in paper_triangle(math.radians(30.0), 4.0).vertices]
    for key in ("k1", "k2", "R_L", "turns", "u_FM", "w_FM"):
        assert plain[key] == tri[key], key
    for a, b in zip(plain["cells"], tri["cells"], strict=True):
        assert a["verdict"] == b["verdict"] and a["w_LM"] == b["w_LM"]
        assert_allclose(b["margin"], a["margin"], rtol=SAME_RTOL)
    assert [(a["name"], a["verdict"]) for a in plain["actuators"]] == [
        (a["name"], a["verdict"]) for a in tri["actuators"]
    ]
    for key in ("leader_clearance", "follower_clearance", "sight_clearance", "until"):
        assert plain["clearance_proof"][key] == tri["clearance_proof"][key], key
    # The same replay; max h_k in its own unit (the triangle's h2 [m] along the ray, the
    # polygon's metres outside the front edge): both negative, equal to first order.
    for key, value in plain["replay"].items():
        if key != "max_h":
            assert tri["replay"][key] == value, key
    assert plain["replay"]["max_h"] < 0.0 and tri["replay"]["max_h"] < 0.0
    assert plain["clearance_proof"]["h_max"] < 0.0 and tri["clearance_proof"]["h_max"] < 0.0


def _edges_here(
    vertices: list[list[float]], leader: np.ndarray, follower: np.ndarray
) -> np.ndarray:
    """Metres of L outside each edge's line in F's camera frame, from the global poses (an
    independent point-in-polygon test: rotate L - F by -theta_F, then (n . p - c) / |n|)."""
    d = leader[:, :2] - follower[:, :2]
    c, s = np.cos(follower[:, 2]), np.sin(follower[:, 2])
    p = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])
    v = np.array(vertices, dtype=np.float64)
    a, b = v, np.roll(v, -1, axis=0)
    n = np.column_stack([b[:, 1] - a[:, 1], a[:, 0] - b[:, 0]])
    return (p @ n.T - np.sum(n * a, axis=1)) / np.hypot(n[:, 0], n[:, 1])


def _replay(cellmap: CellMap):
    scenario = dataclasses.replace(cellmap.scenario, gains=GAINS)
    trace = simulate_mission(cellmap, scenario, R_L={}, sample_dt=SAMPLE_DT)
    leader = leader_tube(cellmap, {})
    follower = follower_tube(cellmap, scenario, trace, margin=LEADER_MARGIN, leader=leader)
    return trace, prove_clearance(cellmap, scenario, leader, follower.tube)


def test_replay_and_tubes_check_the_polygon_not_the_triangle() -> None:
    tri_trace, tri_proof = _replay(_map(None))
    assert tri_trace.max_h < 0.0 and tri_proof.verdict is Verdict.CERTIFIED  # L in the triangle
    trace, proof = _replay(_map(THIN))  # the start is in THIN: the start check passes
    assert_allclose(trace.follower, tri_trace.follower, rtol=0, atol=0)  # K does not steer
    assert trace.edge_h is not None
    oracle = _edges_here(THIN, trace.leader, trace.follower)
    assert_allclose(trace.edge_h, oracle, rtol=0, atol=1e-12)
    assert oracle.max() > 0.0 and oracle[0].max() < 0.0  # L leaves THIN after the start
    assert trace.max_h == pytest.approx(oracle.max(), abs=1e-12)
    assert proof.verdict is Verdict.UNKNOWN and proof.h_max >= oracle.max()
    # NaN fails closed: one NaN sample of the in-view triangle's trace is not "in view".
    nan_h3 = np.where(np.arange(tri_trace.h3.size) == 3, np.nan, tri_trace.h3)
    assert dataclasses.replace(tri_trace, h3=nan_h3).max_h == math.inf


def test_a_plan_whose_replay_leaves_the_polygon_is_not_certified(tmp_path: Path) -> None:
    from viscert.report.mission_report import write_report
    from viscert.report.params_files import dumps_ros_yaml, ros_parameters

    cellmap = _map(THIN)
    plan = check_mission(cellmap, gains=GAINS, R_L={})
    assert plan.verdict is not Verdict.CERTIFIED
    assert any("max h_k" in p for p in plan.replay_problems)
    assert plan.clearance is not None and plan.clearance.h_max > 0.0
    names = {p.name for p in write_report(plan, cellmap, tmp_path)}  # the polygon's figures
    assert {"mission_paths.png", "mission_constraints.png"} <= names
    assert f"footprint: {THIN}" in (tmp_path / "report.md").read_text(encoding="utf-8")
    ros = ros_parameters(plan)  # the robot's K: the polygon, beside the unused alpha, L_s
    assert [[x, y] for x, y in zip(ros["footprint_x_m"], ros["footprint_y_m"], strict=True)] == THIN
    triangle = dataclasses.replace(
        plan, scenario=dataclasses.replace(plan.scenario, footprint=None)
    )
    assert "footprint" not in dumps_ros_yaml(ros_parameters(triangle))  # empty: left out


#: A bad footprint key -> the word the one-line error must contain.
BAD_KEYS: dict[str, tuple[str, str]] = {
    "not a list": ('footprint_vertices_m = "cam.toml"', "follower.footprint_vertices_m:"),
    "clockwise": (
        "footprint_vertices_m = [[0.5, 0.25], [4.0, 2.0], [4.0, -2.0], [0.5, -0.25]]",
        "counter-clockwise",
    ),
    "behind F": (
        "footprint_vertices_m = [[-0.5, 0.0], [4.0, -2.0], [4.0, 2.0]]",
        "follower.footprint_vertices_m[0]",
    ),
    "r_d outside": (
        "footprint_vertices_m = [[2.0, -1.0], [4.0, -1.0], [4.0, 1.0], [2.0, 1.0]]",
        "follower.footprint_vertices_m: ",
    ),
    "collision circle": (
        "footprint_vertices_m = [[0.3, -0.2], [4.0, -2.0], [4.0, 2.0], [0.3, 0.2]]",
        "follower.footprint_vertices_m: ",
    ),
    "a path instead": ('footprint = "cam.toml"', "follower.footprint:"),
    "unit twin": (
        "footprint_vertices = [[0.5, -0.25], [4.0, -2.0], [4.0, 2.0]]",
        "footprint_vertices_m",
    ),
    "start outside": (
        "footprint_vertices_m = [[0.5, -0.25], [3.0, -1.5], [3.0, 1.5], [0.5, 0.25]]",
        "start.follower",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_KEYS))
@pytest.mark.parametrize("command", ["tune", "check-mission"])
def test_bad_footprint_keys_exit_2(case: str, command: str, tmp_path: Path, capsys) -> None:
    line, word = BAD_KEYS[case]
    path = tmp_path / "map.toml"
    path.write_text(FOOTPRINT_LINE.sub(line, _example_text(), count=1), encoding="utf-8")
    out = tmp_path / "out"
    gains = ["--k1", "1", "--k2", "2"] if command == "check-mission" else []
    code = main(
        [command, "--map", str(path), *gains, "--out", str(out), "--report", str(out / "r")]
    )
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("viscert: error: ") and word in err, err
    assert not out.exists()


def test_scenario_flags_keep_the_maps_footprint_and_footprint_flag_replaces_it(
    tmp_path: Path,
) -> None:
    from viscert.cli.mission import _map_overrides

    path = tmp_path / "map.toml"
    path.write_text(_example_text(), encoding="utf-8")
    cellmap = parse_map(tomllib.loads(_example_text()))
    args = build_parser().parse_args(["tune", "--map", str(path), "--rd", "1.4"])
    changed = _map_overrides(args, cellmap)
    assert changed.scenario.formation.r_d == 1.4
    assert changed.scenario.footprint == cellmap.scenario.footprint
    camera = tmp_path / "cam.toml"
    camera.write_text(f"vertices = {THIN}\n", encoding="utf-8")
    args = build_parser().parse_args(["tune", "--map", str(path), "--footprint", str(camera)])
    assert _map_overrides(args, cellmap).scenario.footprint.to_json() == THIN  # type: ignore[union-attr]
