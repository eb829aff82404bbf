"""``viscert tune --map`` input errors: every map validation error and bad option -> exit 2,
one line on stderr naming the problem, nothing written. (The full run: test_mission_tune.)"""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import pytest
from viscert.cli.main import main
from viscert.models.map_format import default_map_text

#: One broken map per kind of validation error, and a word the message must contain.
BROKEN: dict[str, tuple[str, str]] = {
    "unknown key": ("root.colour", "colour"),
    "unit twin": ("sensor.alpha_rad", "alpha_deg"),
    "missing key": ("-robot.r_0_m", "r_0_m"),
    "not a number": ("formation.r_d_m=str", "r_d_m"),
    "bad alpha": ("sensor.alpha_deg=95", "alpha_deg"),
    "bad r_d": ("formation.r_d_m=9", "r_d_m"),
    "cell outside": ("cells.0.x_min_m=-1", "x_min_m"),
    "overlap": ("cells.1.x_min_m=11", "overlap"),
    "empty cell": ("cells.0.x_max_m=0", "x_max_m"),
    "unknown cell": ("plan.sequence=nowhere", "sequence"),
    "bad side": ("plan.goal_side=up", "goal_side"),
    "too fast": ("plan.u_L_mps=9", "u_L_mps"),
    "bad gain": ("plan.k_L_per_s=-1", "k_L_per_s"),
    "goal stop": ("plan.goal_stop_m=0.1", "goal_stop_m"),
    "start in wall": ("start.leader.y_m=0.05", "start.leader"),
    "start out of view": ("start.follower.theta_deg=180", "start.follower"),
    "duplicate name": ("cells.1.name=hall", "name"),
    "offset too wide": ("plan.follower_offset_m=1.5", "follower_offset_m"),
    "negative offset": ("plan.follower_offset_m=-0.1", "follower_offset_m"),
}


def _edit(data: dict, spec: str) -> dict:
    """Apply one edit: ``a.b=value``, ``-a.b`` (delete) or ``a.b`` (add a bogus key)."""
    data = copy.deepcopy(data)
    delete, spec = spec.startswith("-"), spec.lstrip("-")
    path, _, raw = spec.partition("=")
    *parents, last = path.split(".")
    node = data
    for key in parents:
        node = node if key == "root" else node[int(key)] if key.isdigit() else node[key]
    if delete:
        del node[last]
        return data
    value: object = raw if raw else 1.0
    for cast in (int, float):
        try:
            value = cast(raw)
            break
        except ValueError:
            pass
    if last == "sequence":
        value = [raw, "shaft"]
    if raw == "str":
        value = "one"
    node[last] = value
    return data


def _toml(data: dict) -> str:
    """A minimal TOML writer for the map's shapes (tables, arrays of tables, scalars)."""

    def scalar(v: object) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(scalar(x) for x in v) + "]"
        return repr(v)

    out: list[str] = []

    def table(prefix: str, d: dict) -> None:
        plain = {
            k: v
            for k, v in d.items()
            if not isinstance(v, dict | list)
            or (isinstance(v, list) and not (v and isinstance(v[0], dict)))
        }
        if prefix:
            out.append(f"[{prefix}]")
        out.extend(f"{k} = {scalar(v)}" for k, v in plain.items())
        for k, v in d.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                table(name, v)
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                for item in v:
                    out.append(f"[[{name}]]")
                    out.extend(f"{a} = {scalar(b)}" for a, b in item.items())

    table("", data)
    return "\n".join(out) + "\n"


def test_toml_writer_round_trips() -> None:
    data = tomllib.loads(default_map_text())
    assert tomllib.loads(_toml(data)) == data


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_every_map_error_exits_2_with_one_line(case: str, tmp_path: Path, capsys) -> None:
    spec, word = BROKEN[case]
    path = tmp_path / "map.toml"
    path.write_text(_toml(_edit(tomllib.loads(default_map_text()), spec)), encoding="utf-8")
    out = tmp_path / "out"
    code = main(["tune", "--map", str(path), "--out", str(out), "--report", str(out / "r")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("viscert: error: ") and word in err
    assert not out.exists()  # nothing written


@pytest.mark.parametrize("text", ["name = [", ""])
def test_unreadable_or_invalid_toml_exits_2(text: str, tmp_path: Path, capsys) -> None:
    path = tmp_path / "map.toml"
    if text:
        path.write_text(text, encoding="utf-8")
    code = main(["tune", "--map", str(path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "map" in err
    assert not (tmp_path / "o").exists()


def test_bad_options_exit_2(tmp_path: Path, capsys) -> None:
    for opts in (["--follower-offset", "-1"], ["--k1-max", "0"]):
        assert main(["tune", "--map", "--out", str(tmp_path / "o"), *opts]) == 2
        assert capsys.readouterr().err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_corner_with_no_safe_radius_for_any_offset_exits_2(tmp_path: Path, capsys) -> None:
    """A U corridor whose corner cell is 3 m x 3 m: after the second turn E would lie beyond
    that cell's own exit for every R_L the walls allow (even with F straight behind L), so the
    map cannot be flown: exit 2 naming the corner, before any tuning, nothing written."""
    data = tomllib.loads(default_map_text())
    shaft = data["cells"][1]
    shaft["y_min_m"] = -6.0
    data["cells"] += [
        {"name": "corner", "x_min_m": 12.0, "x_max_m": 15.0, "y_min_m": -9.0, "y_max_m": -6.0},
        {"name": "bottom", "x_min_m": 0.0, "x_max_m": 12.0, "y_min_m": -9.0, "y_max_m": -6.0},
    ]
    data["plan"]["sequence"] = ["hall", "shaft", "corner", "bottom"]
    data["plan"]["goal_side"] = "west"
    path = tmp_path / "u.toml"
    path.write_text(_toml(data), encoding="utf-8")
    out = tmp_path / "out"
    code = main(["tune", "--map", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "plan.sequence[2]" in err and "'shaft' -> 'corner'" in err and "next exit" in err
    assert not out.exists()
