"""Writes are atomic: a failure or Ctrl-C mid-write leaves the old files, whole, and no
temporaries; the JSON/YAML pair changes together; ROS 2 YAML is readable by libyaml; and the
CLI turns a crash into UNKNOWN (3) and an interrupt into 130."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from viscert.cli.main import main
from viscert.report import atomic_files
from viscert.report.atomic_files import build_directory, write_texts
from viscert.report.params_files import dumps_ros_yaml

yaml = pytest.importorskip("yaml")  # a test dependency: the robot's reader is libyaml


def test_pair_is_renamed_together(tmp_path: Path) -> None:
    a, b = tmp_path / "p.json", tmp_path / "p.yaml"
    write_texts({a: "old json\n", b: "old yaml\n"})
    write_texts({a: "new json\n", b: "new yaml\n"})
    assert (a.read_text(), b.read_text()) == ("new json\n", "new yaml\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.json", "p.yaml"]


@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_failure_mid_write_keeps_the_old_pair(tmp_path: Path, monkeypatch, error) -> None:
    """A full disk (or Ctrl-C) while the second file is written: neither file changes."""
    a, b = tmp_path / "p.json", tmp_path / "p.yaml"
    write_texts({a: "old json\n", b: "old yaml\n"})
    calls = []
    real = atomic_files.os.fsync

    def flaky(fd: int) -> None:
        calls.append(fd)
        if len(calls) == 2:
            raise error
        real(fd)

    monkeypatch.setattr(atomic_files.os, "fsync", flaky)
    with pytest.raises(type(error)):
        write_texts({a: "new json\n", b: "new yaml\n"})
    assert (a.read_text(), b.read_text()) == ("old json\n", "old yaml\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.json", "p.yaml"]


def test_new_files_get_the_usual_mode(tmp_path: Path) -> None:
    import os

    umask = os.umask(0o022)
    try:
        (path,) = write_texts({tmp_path / "x.json": "{}\n"})
    finally:
        os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o644


def test_interrupted_report_leaves_no_folder(tmp_path: Path) -> None:
    target = tmp_path / "report"

    def build(tmp: Path) -> list[Path]:
        (tmp / "report.md").write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build_directory(target, build)
    assert list(tmp_path.iterdir()) == []


def test_report_into_an_existing_folder_keeps_other_files(tmp_path: Path) -> None:
    target = tmp_path / "report"
    target.mkdir()
    (target / "mine.txt").write_text("keep")
    (target / "report.md").write_text("old")

    def build(tmp: Path) -> list[Path]:
        (tmp / "report.md").write_text("new")
        return [tmp / "report.md"]

    assert build_directory(target, build) == [target / "report.md"]
    assert (target / "report.md").read_text() == "new"
    assert (target / "mine.txt").read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


@pytest.mark.parametrize(
    "text", ["L-corridor", "caf\xe9", "\U0001f600 hall", 'a "q" \\ b', "\x00\t\n\x7f", "\u2028"]
)
def test_ros_yaml_strings_read_back_with_libyaml(text: str) -> None:
    doc = dumps_ros_yaml({"map_name": text, "cell_names": [text, "b"], "k1": 1.5})
    assert doc.isascii()
    params = yaml.load(doc, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    got = params["viscert_follower"]["ros__parameters"]
    assert got == {"map_name": text, "cell_names": [text, "b"], "k1": 1.5}


def _raise(error: BaseException):
    def run(args) -> int:
        raise error

    return run


def test_crash_on_valid_input_is_unknown(capsys, monkeypatch) -> None:
    import viscert.cli.certify as certify

    monkeypatch.setattr(certify, "run", _raise(RuntimeError("solver\nexploded")))
    assert main(["certify", "--json"]) == 3
    out, err = capsys.readouterr()
    assert json.loads(out)["verdict"] == "unknown"
    assert err.count("\n") == 1 and "solver exploded" in err and "Traceback" not in err


def test_interrupt_is_130(capsys, monkeypatch) -> None:
    import viscert.cli.certify as certify

    monkeypatch.setattr(certify, "run", _raise(KeyboardInterrupt()))
    assert main(["certify"]) == 130
    out, err = capsys.readouterr()
    assert out == "" and err == "viscert: interrupted\n"
