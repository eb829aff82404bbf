"""``viscert certify`` end to end: exit codes, JSON, config files, bad input, progress."""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from viscert.cli.certify import PROGRESS_AFTER, StderrProgress
from viscert.cli.main import main

#: A certified LOS set (k1 large enough for the front face, k2 > w_LM / alpha); the paper's
#: law is named, the default is los-measured.
CERTIFIED = ["--law", "los", "--k1", "3", "--k2", "2"]
#: A refuted LOS set: the front corner (k2 pushes phi to 0 where the range shrinks).
REFUTED = ["--law", "los", "--k1", "1", "--k2", "2"]


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """Exit code, stdout and stderr of ``viscert certify argv`` run in-process."""
    try:
        code = main(["certify", *argv])
    except SystemExit as exit_:  # argparse usage errors
        code = int(exit_.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def without_timing(text: str) -> str:
    data = json.loads(text)
    data.pop("timing")
    return json.dumps(data, sort_keys=True)


def test_certified_json(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("viscert.invariance.branch_and_bound")
    code, out, err = run_cli(capsys, *CERTIFIED, "--json")
    assert code == 0
    assert err == ""  # no progress with --json
    cert = json.loads(out)
    assert cert["verdict"] == "certified" and cert["method"] == "interval"
    assert cert["margin"] < 0.0 and cert["digest"].startswith("sha256:")
    assert cert["inputs"]["k1"] == 3.0


def test_refuted_readable_report(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, *REFUTED, "--method", "sampling")
    assert code == 1
    assert "verdict:    refuted" in out
    assert "arithmetic: float64 sampling (not a proof)" in out
    assert "counterexample on" in out and "simulation: leaves K" in out
    assert "corner+front:h2" in out  # the per-face table


def test_unknown_exit_status(capsys: pytest.CaptureFixture[str]) -> None:
    """Without h3 the side faces reach rho = 0, where the measured law is singular."""
    pytest.importorskip("viscert.invariance.branch_and_bound")
    code, out, _ = run_cli(
        capsys, "--law", "los-measured", "--k1", "1", "--k2", "2", "--no-collision", "--json"
    )
    assert code == 3
    assert json.loads(out)["verdict"] == "unknown"


def test_fixed_law_refuted_with_reason(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, "--law", "fixed", "--gamma-deg", "20", "--json")
    assert code == 1
    cert = json.loads(out)
    assert "field centre" in cert["reason"]
    assert cert["counterexample"]["simulation"]["leaves_K"] is True
    assert cert["inputs"]["gamma"] == pytest.approx(0.3490658503988659)


def test_json_is_byte_identical(capsys: pytest.CaptureFixture[str]) -> None:
    first = run_cli(capsys, *REFUTED, "--method", "sampling", "--json")[1]
    again = run_cli(capsys, *REFUTED, "--method", "sampling", "--json")[1]
    assert without_timing(first) == without_timing(again)


def test_config_file_and_flag_override(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    config = tmp_path / "set.toml"
    config.write_text(
        "alpha_deg = 30\nrange = 4.0\nrd = 1.5\nr0 = 0.2\nu_lm = 0.5\nw_lm = 0.3\n"
        'forward_only = true\nk1 = 1\nk2 = 2.0\nlaw = "los"\ngamma_deg = 0\n'
        'method = "sampling"\nno_collision = false\ngrid = 40\n'
    )
    code, out, _ = run_cli(capsys, "--config", str(config), "--json")
    cert = json.loads(out)
    assert code == 1 and cert["inputs"]["forward_only"] is True
    assert cert["method"] == "sampling" and cert["inputs"]["k1"] == 1.0
    code, out, _ = run_cli(capsys, "--config", str(config), "--k2", "0.25", "--json")
    cert = json.loads(out)
    assert cert["inputs"]["k2"] == 0.25 and cert["counterexample"]["constraint"] == "h1"


BAD_FLAGS = [
    (["--alpha-deg", "100"], "alpha_deg"),
    (["--alpha-deg", "nan"], "alpha_deg"),
    (["--range", "-1"], "range"),
    (["--rd", "9"], "rd"),
    (["--r0", "0"], "r0"),
    (["--u-lm", "0"], "u_lm"),
    (["--w-lm", "-0.1"], "w_lm"),
    (["--k1", "-1"], "k1"),
    (["--k2", "abc"], "--k2"),
    (["--law", "straight"], "law"),
    (["--gamma-deg", "270"], "gamma_deg"),
    (["--method", "exact"], "method"),
    (["--grid", "1"], "grid"),
    (["--max-boxes", "0"], "max_boxes"),
    (["--unknown-flag"], "--unknown-flag"),
]


@pytest.mark.parametrize(("argv", "field"), BAD_FLAGS)
def test_bad_flags(capsys: pytest.CaptureFixture[str], argv: list[str], field: str) -> None:
    code, out, err = run_cli(capsys, *argv)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and field in err and "Traceback" not in err


BAD_CONFIGS = [
    ("alpha = 30\n", "alpha"),
    ('k1 = "fast"\n', "k1"),
    ("k1 = true\n", "k1"),
    ("forward_only = 1\n", "forward_only"),
    ("law = 3\n", "law"),
    ('law = "straight"\n', "law"),
    ("grid = 2.5\n", "grid"),
    ("rd = 9.0\n", "rd"),
    ("k1 = nan\n", "k1"),
    ("[certify]\nk1 = 1\n", "certify"),
    ("k1 = = 1\n", "config"),
    ("k1 = 1\nk1 = 2\n", "config"),
]


@pytest.mark.parametrize(("text", "field"), BAD_CONFIGS)
def test_bad_config_files(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, text: str, field: str
) -> None:
    config = tmp_path / "bad.toml"
    config.write_text(text)
    code, out, err = run_cli(capsys, "--config", str(config))
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith(f"viscert: error: {field}")


def test_unreadable_and_binary_config(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00k1")
    for path in (tmp_path / "missing.toml", tmp_path, binary):
        code, out, err = run_cli(capsys, "--config", str(path))
        assert (code, out) == (2, "")
        assert err.count("\n") == 1 and err.startswith("viscert: error: config")


def test_progress_only_on_a_tty_or_after_a_while() -> None:
    now = [0.0]
    quiet = io.StringIO()
    progress = StderrProgress(quiet, clock=lambda: now[0])
    progress("sampling side+", 10)
    assert quiet.getvalue() == ""
    now[0] = PROGRESS_AFTER + 1.0
    progress("sampling front", 20)
    assert "sampling front: 20" in quiet.getvalue() and quiet.getvalue().endswith("\n")


def viscert_script() -> str:
    found = shutil.which("viscert") or str(Path(sys.executable).parent / "viscert")
    if not os.access(found, os.X_OK):
        pytest.fail(f"viscert console script: got {found!r}, expected an installed script")
    return found


def test_installed_console_script() -> None:
    result = subprocess.run(
        [viscert_script(), "certify", *REFUTED, "--method", "sampling", "--grid", "32", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 1, result.stderr
    assert json.loads(result.stdout)["verdict"] == "refuted"
    assert result.stderr == ""
