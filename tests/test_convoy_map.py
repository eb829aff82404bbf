"""Convoy maps (issue 14): ``[convoy] followers = N`` and ``[[convoy.start]]`` poses.

Every bad value is a ParameterError naming its field (exit 2 in the CLI, nothing written); a
map with ``followers = 1`` or without ``[convoy]`` is today's map exactly; the shipped
example ``models/data/convoy_map.toml`` loads with three robots.
"""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path

import pytest
import viscert.cli.main as cli
from viscert.mission.convoy_turns import (
    common_interval,
    convoy_radius,
    link_geometry,
    link_interval,
)
from viscert.mission.turns import corner_geometry, corners, plan_turns
from viscert.models.cellmap import Pose
from viscert.models.errors import ParameterError
from viscert.models.map_format import default_map, default_map_text, parse_map

#: The shipped example convoy map.
CONVOY_MAP = Path(str(resources.files("viscert.models").joinpath("data/convoy_map.toml")))


def convoy() -> dict:
    return tomllib.loads(CONVOY_MAP.read_text("utf-8"))


def error_of(data: dict) -> ParameterError:
    with pytest.raises(ParameterError) as info:
        parse_map(data)
    assert "\n" not in str(info.value)
    return info.value


def test_the_example_convoy_map_has_three_robots() -> None:
    m = parse_map(convoy())
    assert m.followers == 2 and len(m.start_poses) == 3
    assert m.convoy_starts == (Pose(2.25, 0.7, 0.0),)


def test_followers_one_or_no_convoy_is_todays_map() -> None:
    data = tomllib.loads(default_map_text())
    assert parse_map(data) == default_map() and default_map().followers == 1
    one = copy.deepcopy(data)
    one["convoy"] = {"followers": 1}
    assert parse_map(one) == default_map()


@pytest.mark.parametrize(
    ("data", "field", "expected"),
    [
        ({"followers": 0}, "convoy.followers", "an integer"),
        ({"followers": 2.0}, "convoy.followers", "an integer"),
        ({"followers": True}, "convoy.followers", "an integer"),
        ({"followers": 99}, "convoy.followers", "an integer"),
        ({"followers": 3}, "convoy.start", "2 poses"),
        (
            {"followers": 1, "start": [{"x_m": 1.0, "y_m": 1.0, "theta_deg": 0.0}]},
            "convoy.start",
            "none",
        ),
        ({"followers": 2, "speed": 1}, "convoy.speed", "one of the keys"),
    ],
    ids=["zero", "float", "bool", "too-many", "missing-pose", "pose-without-convoy", "unknown-key"],
)
def test_bad_convoy_table_names_the_field(data: dict, field: str, expected: str) -> None:
    m = convoy()
    start = m["convoy"].get("start")
    m["convoy"] = dict(data)
    if data.get("followers") in (2, 3) and "start" not in data:
        m["convoy"]["start"] = start
    err = error_of(m)
    assert err.field == field and expected in str(err)


@pytest.mark.parametrize(
    ("pose", "expected"),
    [
        ({"x_m": 0.1}, "inside the free cells"),  # in the inflated west wall
        ({"x_m": 3.5, "y_m": 0.7}, "robots apart"),  # on top of F1 (3.75, 0.7)
        ({"theta_deg": 180.0}, "in view"),  # facing away: F1 not in F2's view
        ({"x_m": -5.0}, "inside the free cells"),
        ({"theta_rad": 0.0}, "theta"),
    ],
    ids=["wall", "collision", "not-in-view", "outside", "wrong-unit"],
)
def test_bad_convoy_start_names_the_pose(pose: dict, expected: str) -> None:
    data = convoy()
    data["convoy"]["start"][0].update(pose)
    if "theta_rad" in pose:
        del data["convoy"]["start"][0]["theta_deg"]
    err = error_of(data)
    assert err.field.startswith("convoy.start[0]") and expected in str(err)


def test_a_blocked_sight_line_is_refused() -> None:
    """F2 in view of F1 by range and bearing, but the wall corner of the L hides F1."""
    data = convoy()
    data["start"]["leader"].update(x_m=16.5, y_m=-3.0, theta_deg=-90.0)
    data["start"]["follower"].update(x_m=16.0, y_m=-1.0, theta_deg=-90.0)
    data["convoy"]["start"][0].update(x_m=14.0, y_m=0.4, theta_deg=-35.0)
    data["plan"]["sequence"] = ["shaft"]
    err = error_of(data)
    assert err.field == "convoy.start[0]" and "line of sight to follower 1" in str(err)
    data["convoy"]["start"][0].update(x_m=15.5, y_m=1.0, theta_deg=-63.0)  # in the open
    assert parse_map(data).followers == 2


def test_cli_bad_convoy_map_exits_2_and_writes_nothing(tmp_path: Path, capsys) -> None:
    text = CONVOY_MAP.read_text("utf-8")
    head, tail = text.rsplit("[[convoy.start]]", 1)
    path = tmp_path / "m.toml"
    path.write_text(head + "[[convoy.start]]" + tail.replace("x_m = 2.25", "x_m = 0.1"))
    argv = ["--map", str(path), "--k1", "1", "--k2", "2", "--R-L", "3", "--out", str(tmp_path)]
    code = cli.main(["check-mission", *argv])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.startswith("viscert: error: convoy.start[0]:") and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.toml"]


# ------------------------------------------------------------------ turning radii of a convoy
def test_a_follower_of_a_follower_turns_tighter() -> None:
    """Link i's trailer circle is sqrt(R^2 - i r_d^2): its safe R_L range starts higher."""
    m = parse_map(convoy())
    (k,) = corners(m)
    geom = corner_geometry(m, k, 0.05)
    lows = [link_interval(geom, i).R_L_min for i in (1, 2, 3)]
    assert all(v is not None for v in lows)
    assert lows[0] < lows[1] < lows[2]  # type: ignore[operator]
    g2 = link_geometry(geom, 2)
    assert g2.rd == pytest.approx(math.sqrt(2) * geom.rd) and g2.offset == pytest.approx(0.1)
    R = 4.0  # the nested circles: F2 behind F1 behind L is the circle of one sqrt(2) r_d trailer
    f1 = math.sqrt(R**2 - geom.rd**2)
    assert math.sqrt(f1**2 - geom.rd**2) == pytest.approx(math.sqrt(R**2 - g2.rd**2))


def test_convoy_radius_is_safe_for_every_follower_and_todays_for_one() -> None:
    m = parse_map(convoy())
    (k,) = corners(m)
    geom = corner_geometry(m, k, 0.05)
    iv = link_interval(geom, 1)
    assert convoy_radius(iv, 1) == 0.5 * (iv.R_L_min + iv.R_L_max)  # type: ignore[operator]
    lo, hi = common_interval(geom, 2)  # type: ignore[misc]
    R = convoy_radius(iv, 2)
    assert R is not None and lo <= R <= hi
    for i in (1, 2):
        one = link_interval(geom, i)
        assert one.R_L_min <= R <= one.R_L_max  # type: ignore[operator]
    # today's map: plan_turns picks the middle of link 1's interval, as before
    (turn,) = plan_turns(default_map(), 0.05)
    assert 0.5 * (turn.interval.R_L_min + turn.interval.R_L_max) == turn.R_L  # type: ignore[operator]


def test_nested_trailer_circles_by_simulation() -> None:
    """Independent oracle of link_geometry's r_d -> sqrt(i) r_d: a chain of kinematic trailers
    (each moves along the rod to its predecessor, the rod length kept) behind a leader on a
    circle of radius R settles on the circles sqrt(R^2 - i r_d^2)."""
    import numpy as np

    R, rd, dt, steps = 4.0, 1.5, 4e-3, 15_000
    omega = 1.0 / R  # leader speed 1 m/s
    chain = [np.array([R, 0.0]), np.array([R, -rd]), np.array([R, -2 * rd])]
    for k in range(steps):
        t = (k + 1) * dt
        previous = chain[0]
        chain[0] = np.array([R * math.cos(omega * t), R * math.sin(omega * t)])
        velocity = (chain[0] - previous) / dt
        for i in (1, 2):
            rod = chain[i - 1] - chain[i]
            e = rod / np.linalg.norm(rod)
            moved = float(velocity @ e) * e
            chain[i] = chain[i] + moved * dt
            velocity = moved
    for i in (1, 2):
        assert np.linalg.norm(chain[i]) == pytest.approx(math.sqrt(R**2 - i * rd**2), abs=2e-2)


def test_a_radius_unsafe_for_the_second_follower_is_named() -> None:
    from viscert.mission.convoy_plan import ConvoyTurn

    m = parse_map(convoy())
    (k,) = corners(m)
    geom = corner_geometry(m, k, 0.05)
    ivs = (link_interval(geom, 1), link_interval(geom, 2))
    lo2 = ivs[1].R_L_min
    assert lo2 is not None and ivs[0].R_L_min is not None and ivs[0].R_L_min < lo2
    tight = 0.5 * (ivs[0].R_L_min + lo2)  # safe for F1, too tight for F2
    assert ConvoyTurn(k, tight, ivs).failing_link() == 2
    assert ConvoyTurn(k, convoy_radius(ivs[0], 2), ivs).failing_link() is None
    data = ConvoyTurn(k, tight, ivs).to_json()
    assert data["safe_for_every_robot"] is False and len(data["links"]) == 2
