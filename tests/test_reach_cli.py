"""``viscert reach`` and ``viscert falsify`` end to end: JSON keys, files, bad input."""

from __future__ import annotations

import json
import os

import pytest
from viscert.cli.main import main


def _run(capsys, argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_reach_certified_default_is_invariant(capsys, tmp_path) -> None:
    boxes = tmp_path / "boxes.json"
    code, out, err = _run(
        capsys, ["reach", "--json", "--samples", "20", "--boxes", str(boxes), "--query=-1.5,0,0"]
    )
    assert code == 0, err
    result = json.loads(out)
    assert {"inner_fraction", "outer_fraction", "boxes", "verdict", "timing"} <= set(result)
    assert result["verdict"] == "invariant" and result["inner_fraction"] == 1.0
    assert result["outer_fraction"] == 0.0
    assert result["query"]["answer"] == "inside"
    written = json.loads(boxes.read_text())
    assert written["boxes"] == result["boxes"] and written["boxes"]


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["reach", "--query", "1,2"], "query"),
        (["reach", "--query", "1,nan,2"], "query"),
        (["reach", "--samples", "0"], "samples"),
        (["reach", "--seed", "-1"], "seed"),
        (["reach", "--rd", "9"], "rd"),
        (["falsify"], "from"),
        (["falsify", "--from", "a,b,c"], "from"),
        (["falsify", "--from=-2,0,0", "--horizon", "-1"], "horizon"),
        (["falsify", "--from=-2,0,0", "--intervals", "0"], "intervals"),
        (["falsify", "--from=-2,0,0", "--plot", "x.txt"], "plot"),
        # states outside K (the kernel, the tubes and the falsifier are about states of K)
        (["reach", "--query", "1e308,0,0"], "query"),
        (["falsify", "--from", "9,0,0"], "from"),
        (["reach", "--horizon", "1", "--from", "-1,1,0"], "from"),
        # budgets bounded; a negative state is a value even without "=" (not an option)
        (["falsify", "--from", "-2,0,0", "--horizon", "1e308"], "horizon"),
        (["falsify", "--from", "-2,0,0", "--intervals", "1000000000"], "intervals"),
        (["reach", "--horizon", "1e308", "--from", "-2,0,0"], "horizon"),
        (["reach", "--samples", "1000000000"], "samples"),
    ],
)
def test_bad_input_exits_2_naming_the_field(capsys, argv, field) -> None:
    code, out, err = _run(capsys, argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"viscert: error: {field}: got ")


def test_reach_boxes_in_a_missing_folder_is_bad_input_and_writes_nothing(capsys, tmp_path):
    target = tmp_path / "missing" / "boxes.json"
    code, _, err = _run(capsys, ["reach", "--boxes", str(target)])
    assert code == 2 and err.startswith("viscert: error: boxes: got ")
    assert not target.exists() and not os.path.exists(target.parent)


def test_falsify_fixed_law_leaves_k_with_replay(capsys) -> None:
    code, out, err = _run(
        capsys,
        [
            "falsify",
            "--law",
            "fixed",
            "--from=-2,0.3,0.1",
            "--horizon",
            "2",
            "--intervals",
            "10",
            "--json",
        ],
    )
    assert code == 1, err
    result = json.loads(out)
    assert result["leaves_K"] and result["replay"]["leaves_K"]
    assert result["exit_time"] == result["replay"]["t_exit"]
    assert len(result["leader"]["u_L"]) == 10


def test_reach_tube_mode_json(capsys) -> None:
    code, out, err = _run(
        capsys, ["reach", "--horizon", "1", "--from=-1.5,0,0", "--from-radius", "0.05", "--json"]
    )
    assert code == 0, err
    result = json.loads(out)
    assert result["verdict"] == "kept" and result["proved_until"] == 1.0
    assert result["witness"] is None


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["reach", "--from=-1.5,0,0"], "horizon"),
        (["reach", "--horizon", "1"], "from"),
        (["reach", "--horizon", "0", "--from=-1.5,0,0"], "horizon"),
        (["reach", "--horizon", "1", "--from=-1.5,0,0", "--from-radius", "-1"], "from_radius"),
        (["reach", "--plot", "figure.pdf"], "plot"),
    ],
)
def test_tube_and_plot_bad_input(capsys, argv, field) -> None:
    code, out, err = _run(capsys, argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"viscert: error: {field}: got ")


@pytest.mark.parametrize("suffix", [".svg", ".png"])
def test_reach_plot_is_deterministic(capsys, tmp_path, suffix) -> None:
    files = [tmp_path / f"a{suffix}", tmp_path / f"b{suffix}"]
    for path in files:
        code, _, err = _run(capsys, ["reach", "--samples", "5", "--plot", str(path)])
        assert code == 0, err
    assert files[0].read_bytes() == files[1].read_bytes() and files[0].stat().st_size > 1000


@pytest.mark.parametrize(
    ("content", "field"),
    [
        ("not json", "from"),
        ("[1, 2]", "from"),
        ('{"size": 1}', "from"),
        ('{"lower": [0, 0], "upper": [1, 1, 1]}', "from.lower"),
        ('{"lower": [-1.6, 0, 0], "upper": [-1.7, 0.1, 0.1]}', "from.upper"),
        ('{"lower": [-1.6, 0, NaN], "upper": [-1.5, 0.1, 0.1]}', "from"),
        ('{"boxes": []}', "from.boxes"),
        ('{"boxes": [{"rho": [1, 2], "phi": [0, 0.1]}]}', "from.boxes[0].theta"),
        ('{"boxes": [{"rho": [0, 2], "phi": [0, 0.1], "theta": [0, 1]}]}', "from.boxes[0].rho"),
        ('{"rho": [1, 2], "phi": [0.2, 0.1], "theta": [0, 1]}', "from.phi"),
        ('{"rho": [1, 2], "phi": [0, 4], "theta": [0, 1]}', "from.phi"),
        ('{"rho": [1, true], "phi": [0, 0.1], "theta": [0, 1]}', "from.rho"),
    ],
)
def test_tube_box_file_bad_input_names_the_field(capsys, tmp_path, content, field) -> None:
    path = tmp_path / "start.json"
    path.write_text(content)
    code, out, err = _run(capsys, ["reach", "--law", "los", "--horizon", "1", "--from", str(path)])
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"viscert: error: {field}: got "), err


def test_tube_box_file_json_and_radius_conflict(capsys, tmp_path) -> None:
    path = tmp_path / "start.json"
    path.write_text('{"lower": [-1.55, -0.05, -0.05], "upper": [-1.45, 0.05, 0.05]}')
    argv = ["reach", "--law", "los", "--horizon", "1", "--from", str(path)]
    code, _, err = _run(capsys, [*argv, "--from-radius", "0.1"])
    assert code == 2 and err.startswith("viscert: error: from_radius: got ")
    code, out, err = _run(capsys, [*argv, "--json"])
    assert code == 0, err
    result = json.loads(out)
    assert result["verdict"] == "kept" and result["proved_until"] == 1.0
    assert result["start_boxes"] == [{"index": 0, "verdict": "kept", "proved_until": 1.0}]
