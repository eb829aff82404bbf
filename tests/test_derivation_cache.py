"""The per-machine derivation cache: a hit gives the same certificate, a corrupt or stale entry
is rebuilt, a source change makes a new key, racing writers leave a whole file."""

from __future__ import annotations

import importlib.metadata
import json
import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

import pytest
import sympy
from viscert.models import derivation_cache as dc


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv(dc.CACHE_ENV, str(tmp_path))
    return tmp_path


class Builder:
    """A build function that counts its calls."""

    def __init__(self, value: object) -> None:
        self.value, self.calls = value, 0

    def __call__(self) -> object:
        self.calls += 1
        return self.value


def entries(folder: Path) -> list[Path]:
    return sorted(folder.rglob("*.pickle"))


def test_hit_returns_the_stored_value_without_building(cache: Path) -> None:
    value = (sympy.sin(sympy.Symbol("x", real=True)) + 1, [1.5, "a"])
    first, second = Builder(value), Builder(None)
    assert dc.cached(("t", 1), first) == value
    assert dc.cached(("t", 1), second) == value
    assert (first.calls, second.calls) == (1, 0)
    assert len(entries(cache)) == 1


@pytest.mark.parametrize("damage", ["flip", "truncate", "empty", "magic"])
def test_corrupt_entry_is_rebuilt_and_rewritten(cache: Path, damage: str) -> None:
    dc.cached("v", Builder([1, 2, 3]))
    (path,) = entries(cache)
    blob = bytearray(path.read_bytes())
    if damage == "flip":
        blob[-3] ^= 0xFF
    elif damage == "truncate":
        blob = blob[: len(blob) // 2]
    elif damage == "empty":
        blob = bytearray()
    else:
        blob[:4] = b"XXXX"
    path.write_bytes(bytes(blob))
    rebuild = Builder([1, 2, 3])
    assert dc.cached("v", rebuild) == [1, 2, 3]
    assert rebuild.calls == 1
    again = Builder(None)
    assert dc.cached("v", again) == [1, 2, 3] and again.calls == 0  # rewritten whole


def test_entry_of_another_name_is_not_trusted(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Two names landing on one file (a collision of the file tag) never swap values."""
    monkeypatch.setattr(dc, "_file_of", lambda folder, name, sources: folder / "same.pickle")
    dc.cached("a", Builder("value of a"))
    other = Builder("value of b")
    assert dc.cached("b", other) == "value of b" and other.calls == 1


def test_source_change_makes_a_new_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    source = tmp_path / "generator.py"
    source.write_text("A = 1\n")
    dc.source_key.cache_clear()
    before = dc.source_key((str(source),))
    source.write_text("A = 2\n")
    dc.source_key.cache_clear()
    after = dc.source_key((str(source),))
    assert before != after
    monkeypatch.setattr(importlib.metadata, "version", lambda name: "0.0.0-other")
    dc.source_key.cache_clear()
    assert dc.source_key((str(source),)) not in (before, after)
    dc.source_key.cache_clear()


def test_the_key_names_the_installed_sympy() -> None:
    """The version in the key (read without importing sympy) is the imported sympy's."""
    assert dc._sympy_version() == sympy.__version__


def test_model_sources_are_in_the_key() -> None:
    names = {Path(p).name for p in dc._model_sources()}
    assert {"lie.py", "closed_loop.py", "codegen.py", "derivation_cache.py"} <= names


def test_cache_off_and_unwritable_folder_still_build(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(dc.CACHE_ENV, dc.CACHE_OFF)
    off = Builder(7)
    assert dc.cached("x", off) == 7 and dc.cached("x", off) == 7 and off.calls == 2
    blocked = tmp_path / "file-not-folder"
    blocked.write_text("")
    monkeypatch.setenv(dc.CACHE_ENV, str(blocked))
    assert dc.cached("x", Builder(8)) == 8


def _race(folder: str, rounds: int) -> None:
    os.environ[dc.CACHE_ENV] = folder
    for i in range(rounds):
        value = dc.cached(("race", i), lambda i=i: list(range(i, i + 2000)))
        if value != list(range(i, i + 2000)):
            raise SystemExit(1)


def test_two_processes_racing_on_the_same_keys(cache: Path) -> None:
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=_race, args=(str(cache), 40)) for _ in range(2)]
    for w in workers:
        w.start()
    for w in workers:
        w.join(timeout=120)
    assert [w.exitcode for w in workers] == [0, 0]
    assert len(entries(cache)) == 40
    assert not list(cache.rglob(".tmp-*"))  # no temporary file left behind
    for i in range(40):
        check = Builder(None)
        assert dc.cached(("race", i), check) == list(range(i, i + 2000)) and check.calls == 0


def _certificate(folder: str) -> dict[str, object]:
    env = {**os.environ, dc.CACHE_ENV: folder}
    out = subprocess.run(
        [sys.executable, "-m", "viscert.cli.main", "certify", "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=240,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    cert = json.loads(out.stdout)
    cert.pop("timing")
    return cert


def test_cache_hit_gives_the_identical_certificate(tmp_path: Path) -> None:
    folder = str(tmp_path / "cache")
    cold = _certificate(folder)
    assert entries(Path(folder)), "the cold run stored its derivations"
    warm = _certificate(folder)
    assert cold == warm
    # a corrupt entry is rebuilt, and the certificate is still the same
    for path in entries(Path(folder)):
        path.write_bytes(path.read_bytes()[:-7])
    assert _certificate(folder) == cold
