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
        capsys, "certify", "--footprint", TRAPEZOID, "--law", "los", "--method", "sos"
    )
    assert code == 2 and out == "" and "no footprint with the SOS method" in err
    code, out, err = run_cli(capsys, "falsify", "--footprint", TRAPEZOID)
    assert code == 2 and out == ""  # a command that does not prove footprints has no flag
