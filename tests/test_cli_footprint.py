"""``viscert certify --footprint FILE.toml`` end to end (issue 14): verdicts, the vertices in
the JSON, and exit 2 with the reason for bad polygons and bad files (nothing on stdout)."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import pytest
from viscert.cli.main import main

TRAPEZOID = str(resources.files("viscert.models").joinpath("data/footprint_trapezoid.toml"))
SECTOR = str(resources.files("viscert.models").joinpath("data/footprint_sector_offset.toml"))


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exit_:  # argparse usage errors
        code = int(exit_.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def test_certified_footprint_json_names_the_vertices(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(
        capsys,
        "certify",
        "--footprint",
        TRAPEZOID,
        "--law",
        "los",
        "--method",
        "interval",
        "--json",
    )
    assert code == 0
    cert = json.loads(out)
    assert cert["verdict"] == "certified"
    assert cert["inputs"]["footprint"] == [[0.5, -0.25], [3.0, -1.5], [3.0, 1.5], [0.5, 0.25]]
    assert {f["name"] for f in cert["faces"]} >= {"edge0", "edge3", "vertex2:edge1"}


def test_sampling_and_refuted_footprints(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(
        capsys, "certify", "--footprint", SECTOR, "--method", "sampling", "--grid", "64", "--json"
    )
    assert code == 3 and json.loads(out)["inputs"]["footprint"][0] == [0.0, 0.0]
    code, out, _ = run_cli(
        capsys, "certify", "--footprint", SECTOR, "--law", "los", "--k2", "0.5", "--json"
    )
    cert = json.loads(out)
    assert code == 1 and cert["verdict"] == "refuted"
    assert cert["counterexample"]["constraint"] == "edge"
    assert cert["counterexample"]["simulation"]["leaves_K"] is True


BAD_FILES = {
    "clockwise.toml": ("vertices = [[0, 0], [3, 1], [3, -1]]", "clockwise"),
    "concave.toml": ("vertices = [[0, 0], [3, -1], [1, 0], [3, 1]]", "non-convex"),
    "collinear.toml": ("vertices = [[0, 0], [1, -1], [2, -2], [3, 1]]", "collinear"),
    "behind.toml": ("vertices = [[-1, -1], [3, -1], [3, 1], [-1, 1]]", "in front of the camera"),
    "outside.toml": ("vertices = [[2, -1], [3, -1], [3, 1]]", "desired position"),
    "two.toml": ("vertices = [[0, 0], [3, -1]]", "between 3 and"),
    "key.toml": ("vertices = [[0, 0], [3, -1], [3, 1]]\ncolour = 1", "footprint.colour"),
    "text.toml": ('vertices = "a triangle"', "a list of [x, y] vertices"),
    "syntax.toml": ("vertices = [[0, 0], [3, -1]", "footprint"),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_footprints_exit_2_with_the_reason(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, name: str
) -> None:
    text, reason = BAD_FILES[name]
    path = tmp_path / name
    path.write_text(text + "\n")
    code, out, err = run_cli(capsys, "certify", "--footprint", str(path), "--json")
    assert code == 2 and out == ""
    assert "footprint" in err and reason in err and "Traceback" not in err


def test_missing_file_sos_and_unsupported_commands(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, out, err = run_cli(capsys, "certify", "--footprint", str(tmp_path / "none.toml"))
    assert code == 2 and out == "" and "a readable file" in err
    code, out, err = run_cli(
        capsys, "certify", "--footprint", SECTOR, "--law", "fixed", "--method", "sos"
    )  # SOS covers every footprint edge (tests/test_sos_edge_frame.py), not the fixed law
    assert code == 2 and out == "" and "law" in err and "Traceback" not in err
    code, out, err = run_cli(capsys, "falsify", "--footprint", TRAPEZOID)
    assert code == 2 and out == ""  # a command that does not prove footprints has no flag


def test_region_on_the_offset_sector_matches_the_closed_form(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """los law: on the bearing face phi = phi_e, hdot = -k2 |phi_e| + w_LM (phidot = -k2 phi +
    w_L), so k2 > w_LM / |phi_e| for the side nearer the axis (-20 deg here) is the exact
    least k2 (the front chords need less)."""
    import math
    import tomllib

    code, out, _ = run_cli(capsys, "region", "--footprint", SECTOR, "--law", "los", "--json")
    assert code == 0
    region = json.loads(out)
    assert region["inputs"]["footprint"][0] == [0.0, 0.0]
    x, y = tomllib.loads(Path(SECTOR).read_text())["vertices"][1]
    closed = region["inputs"]["w_LM"] / abs(math.atan2(y, x))
    assert region["k2_min_lower"] <= closed + 1e-9 <= region["k2_min"] + 2e-9
    assert region["k2_min"] <= 1.01 * closed


def test_tune_and_sampled_control_take_a_footprint(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(
        capsys, "tune", "--footprint", TRAPEZOID, "--law", "los-measured", "--u-fm", "3", "--json"
    )
    tuned = json.loads(out)
    assert code == 0 and tuned["certificate"]["verdict"] == "certified"
    assert tuned["certificate"]["inputs"]["footprint"][1] == [3.0, -1.5]
    code, out, _ = run_cli(
        capsys,
        "certify",
        "--footprint",
        TRAPEZOID,
        "--law",
        "los-measured",
        "--sample-period",
        "0.01",
        "--latency",
        "0.005",
        "--json",
    )
    cert = json.loads(out)
    assert code == 0 and cert["verdict"] == "certified"
    assert cert["inputs"]["footprint"][0] == [0.5, -0.25]
    assert cert["time_model"]["sample_period_s"] == 0.01


def test_the_sampled_loop_covers_the_footprint_not_the_triangle() -> None:
    """The speed bound behind the sampled argument is taken over a polar box containing the
    footprint's K: its least range (0.5 m, not 2 r_0) and its vertex bearings."""
    import dataclasses
    import math
    import tomllib

    from viscert.invariance.sampled_enclosure import k_polar_box
    from viscert.models.footprint import footprint_from_table
    from viscert.models.parameters import default_scenario

    fp = footprint_from_table(tomllib.loads(Path(TRAPEZOID).read_text()))
    lo, hi, phi_lo, phi_hi = k_polar_box(dataclasses.replace(default_scenario(), footprint=fp))
    assert lo <= 0.5 < lo + 1e-12 and hi >= math.hypot(3.0, 1.5) > hi - 1e-12
    assert phi_lo <= -math.atan(0.5) and phi_hi >= math.atan(0.5)
    assert phi_hi - math.atan(0.5) < 1e-12
