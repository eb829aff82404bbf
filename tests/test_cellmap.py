"""Map format and validation: every error kind names its field; geometry helpers by oracle."""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from viscert.models.cellmap import Cell, shared_face
from viscert.models.errors import ParameterError
from viscert.models.map_format import default_map, default_map_text, load_map, parse_map

CLEARANCE_ATOL = 1e-12


def base() -> dict:
    return tomllib.loads(default_map_text())


def error_of(data: dict) -> ParameterError:
    with pytest.raises(ParameterError) as info:
        parse_map(data)
    assert "\n" not in str(info.value)  # one line, as the CLI prints it
    return info.value


def test_default_map_loads_and_is_an_l_corridor() -> None:
    m = default_map()
    assert [c.name for c in m.plan_cells] == ["hall", "shaft"]
    face = m.exit_face(0)
    assert face.normal == (1.0, 0.0) and face.midpoint == (12.0, 1.5)
    assert m.exit_face(1).normal == (0.0, -1.0)


def test_load_map_reads_a_file_and_reports_bad_files(tmp_path) -> None:
    path = tmp_path / "m.toml"
    path.write_text(default_map_text())
    assert load_map(path) == default_map()
    path.write_text("name = [")
    with pytest.raises(ParameterError, match=r"^map: .*valid TOML"):
        load_map(path)
    with pytest.raises(ParameterError, match=r"^map: .*readable file"):
        load_map(tmp_path / "missing.toml")


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d["sensor"].update(colour="red"), "sensor.colour"),
        (lambda d: d.update(extra=1), "extra"),
        (lambda d: d["sensor"].update(alpha_rad=d["sensor"].pop("alpha_deg")), "sensor.alpha_rad"),
        (lambda d: d["cells"][0].update(x_max=d["cells"][0].pop("x_max_m")), "cells[0].x_max"),
        (lambda d: d["robot"].update(r_0_m="0.2 m"), "robot.r_0_m"),
        (lambda d: d["plan"].pop("u_L_mps"), "plan.u_L_mps"),
    ],
    ids=["unknown-key", "unknown-top-key", "wrong-unit", "unit-missing", "string-value", "missing"],
)
def test_keys_and_units(edit, field) -> None:
    data = base()
    edit(data)
    assert error_of(data).field == field


def test_degenerate_cell() -> None:
    data = base()
    data["cells"][0]["x_max_m"] = data["cells"][0]["x_min_m"]
    assert error_of(data).field == "cells[0].x_max_m"


def test_cell_outside_workspace() -> None:
    data = base()
    data["cells"][1]["x_max_m"] = 16.0
    assert error_of(data).field == "cells[1].x_max_m"


def test_overlapping_cells() -> None:
    data = base()
    data["cells"][1]["x_min_m"] = 11.0
    err = error_of(data)
    assert err.field == "cells[1]" and "overlap" in err.expected


def test_successor_shares_no_face() -> None:
    data = base()
    data["cells"][1].update(y_min_m=-9.0, y_max_m=-1.0)  # only apart from the hall
    data["start"]["leader"]["x_m"] = 4.0
    err = error_of(data)
    assert err.field == "plan.sequence[1]" and "sharing a face" in err.expected


def test_successor_touching_at_a_corner_only() -> None:
    data = base()
    data["cells"][1].update(y_min_m=-9.0, y_max_m=0.0)  # meets the hall in (12, 0)
    assert error_of(data).field == "plan.sequence[1]"


def test_exit_face_narrower_than_the_robots() -> None:
    data = base()
    data["cells"][1].update(y_min_m=-9.0, y_max_m=0.3)  # shares 0.3 m < 2 r_0 = 0.4 m
    err = error_of(data)
    assert err.field == "plan.sequence[0]" and "2 r_0" in err.expected


def test_cell_too_shallow_for_an_inward_field() -> None:
    data = base()
    data["cells"][0]["x_min_m"] = 11.0  # depth 1 m < 1.5 / sqrt 2 ... fails after start check
    data["start"]["leader"]["x_m"] = 11.5
    err = error_of(data)
    assert err.field == "cells[0]" and "sqrt 2" in err.expected


def test_unknown_cell_in_sequence_and_repeats() -> None:
    data = base()
    data["plan"]["sequence"] = ["hall", "attic"]
    assert error_of(data).field == "plan.sequence[1]"
    data["plan"]["sequence"] = ["hall", "shaft", "hall"]
    assert error_of(data).field == "plan.sequence[2]"


def test_bad_goal_and_leader_constants() -> None:
    for key, value in (
        ("goal_side", "up"),
        ("goal_stop_m", 0.1),
        ("u_L_mps", 0.9),
        ("k_L_per_s", -1.0),
    ):
        data = base()
        data["plan"][key] = value
        assert error_of(data).field == f"plan.{key}"


def test_scenario_errors_name_the_map_key() -> None:
    data = base()
    data["formation"]["r_d_m"] = 9.0
    assert error_of(data).field == "formation.r_d_m"
    data = base()
    data["sensor"]["alpha_deg"] = 95.0
    assert error_of(data).field == "sensor.alpha_deg"


def test_start_outside_free_space() -> None:
    data = base()
    data["start"]["follower"]["y_m"] = 0.1  # closer than r_0 to the wall
    assert error_of(data).field == "start.follower"
    data = base()
    data["start"]["leader"].update(x_m=13.5, y_m=-4.0)  # free, but not in the first cell
    assert error_of(data).field == "start.leader"


def test_start_not_in_K() -> None:
    data = base()
    data["start"]["follower"]["theta_deg"] = 90.0  # L outside the cone of view
    err = error_of(data)
    assert err.field == "start.follower" and "in K" in err.expected


def test_start_line_of_sight_through_a_wall() -> None:
    data = base()
    # F below the inner corner sees L in its cone, but the segment F-L crosses the corner.
    data["start"]["leader"].update(x_m=10.5, y_m=0.5, theta_deg=0.0)
    data["start"]["follower"].update(x_m=12.5, y_m=-1.0, theta_deg=143.0)
    err = error_of(data)
    assert err.field == "start.follower" and "line of sight" in err.expected


def test_wall_distance_against_brute_force() -> None:
    m = default_map()
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 15, 400), rng.uniform(-9, 3, 400)
    # brute force: distance to a dense sampling of the walls' boundary
    s = np.linspace(0, 1, 3001)
    pts = np.concatenate(
        [np.c_[x0 + s * (x1 - x0), y0 + s * (y1 - y0)] for x0, y0, x1, y1 in m.walls]
    )
    inside = (m.cells[0].contains(x, y)) | (m.cells[1].contains(x, y))
    brute = np.hypot(x[:, None] - pts[:, 0], y[:, None] - pts[:, 1]).min(axis=1)
    got = m.wall_distance(x, y)
    np.testing.assert_allclose(np.abs(got[inside]), brute[inside], atol=1e-2, rtol=0)
    assert (got[~inside] <= 0).all()


def test_line_of_sight_against_dense_sampling() -> None:
    m = default_map()
    rng = np.random.default_rng(1)
    a = np.c_[rng.uniform(0, 12, 300), rng.uniform(0, 3, 300)]
    b = np.c_[rng.uniform(12, 15, 300), rng.uniform(-9, 3, 300)]
    s = np.linspace(0, 1, 4001)[:, None]
    px, py = a[:, 0] + s * (b[:, 0] - a[:, 0]), a[:, 1] + s * (b[:, 1] - a[:, 1])
    brute = (m.wall_distance(px, py) < -1e-9).any(axis=0)
    got = m.line_of_sight_blocked(a[:, 0], a[:, 1], b[:, 0], b[:, 1])
    assert (got == brute).mean() > 0.99 and got.any() and (~got).any()


boxes = st.tuples(st.integers(0, 8), st.integers(1, 6), st.integers(0, 8), st.integers(1, 6))


@given(boxes, boxes)
def test_shared_face_matches_geometry(a, b) -> None:
    ca = Cell("a", a[0], a[0] + a[1], a[2], a[2] + a[3])
    cb = Cell("b", b[0], b[0] + b[1], b[2], b[2] + b[3])
    face = shared_face(ca, cb)
    if face is None:
        return
    assert ca.overlap_area(cb) == 0.0 and face.width > 0
    mx, my = face.midpoint
    nx, ny = face.normal
    assert ca.contains(mx - 1e-6 * nx, my - 1e-6 * ny)
    assert cb.contains(mx + 1e-6 * nx, my + 1e-6 * ny)


@given(st.floats(0.5, 11.0), st.floats(0.5, 4.0), st.booleans())
def test_random_second_cells_parse_or_fail_with_a_field(width, length, overlap) -> None:
    """Valid rectangles below the hall parse; overlapping ones are rejected naming a cell."""
    data = copy.deepcopy(base())
    x0 = 12.0 - (0.5 if overlap else 0.0)
    data["cells"][1].update(
        x_min_m=x0, x_max_m=min(x0 + width, 15.0), y_min_m=3.0 - length - 6, y_max_m=3.0
    )
    try:
        m = parse_map(data)
    except ParameterError as err:
        assert err.field.startswith(("cells[", "plan.", "start."))
        assert overlap or math.isfinite(width)
    else:
        assert not overlap
        assert m.clearance(m.start_leader.x, m.start_leader.y) >= -CLEARANCE_ATOL
