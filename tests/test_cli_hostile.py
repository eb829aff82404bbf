"""Hostile-but-fair input to every CLI entry point: the bad-input contract, property-tested.

The contract (issue 10, part 4): the exit code is one of 0, 1, 2, 3; exit 2 is exactly one
stderr line ``viscert: error: FIELD: got X, expected Y`` and nothing on stdout; no traceback
ever; nothing is written on exit 2; and an input rejected when written one way (a map key, a
config key) is never certified when written another way (a flag). The commands run in-process
through :func:`viscert.cli.main.main`. ``tune --map`` takes ~40 s, so it only gets inputs that
must fail validation (nan, inf, 1e308, huge integers are outside every field's range).
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from viscert.cli.main import main
from viscert.models.map_format import default_map_text
from viscert.models.parameters import SCENARIO_FIELDS

#: The ci profile's settings, plus: capsys is read (and so reset) after every run.
in_process = settings(
    suppress_health_check=[
        HealthCheck.function_scoped_fixture,
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
    ]
)
#: The one line of a bad-input exit.
ERROR_LINE = re.compile(r"viscert: error: ([^:\s][^:]*): got .*, expected .+")
#: Cheap settings for certify runs that pass validation (the value under test comes after).
FAST = ["--method", "sampling", "--grid", "16"]
#: Values outside every scenario field's range, whatever the field (|x| > 1e6 or not finite).
ALWAYS_INVALID: tuple[object, ...] = (math.nan, math.inf, -math.inf, 1e308, -1e308, 10**400)
#: The scenario keys that take numbers, and their flags.
NUMBER_FIELDS = [f for f in SCENARIO_FIELDS if f.kind is float]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def files_under(path: Path) -> set[Path]:
    return set(path.rglob("*")) if path.exists() else set()


def assert_contract(code: int, out: str, err: str) -> None:
    """The exit code, the one-line error and no traceback (strict JSON when JSON is printed)."""
    assert code in (0, 1, 2, 3), (code, err)
    assert "Traceback" not in err and "Traceback" not in out
    if code == 2:
        assert out == ""
        assert err.count("\n") == 1, err
        assert ERROR_LINE.fullmatch(err.rstrip("\n")), err
    if out.lstrip().startswith("{"):
        json.loads(out, parse_constant=_no_constant)


def _no_constant(name: str) -> None:
    raise AssertionError(f"non-strict JSON constant {name}")


def flag_text(value: object) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def toml_text(value: object) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value).replace("inf", "inf")
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


hostile_numbers = st.one_of(
    st.sampled_from([*ALWAYS_INVALID, -1.0, 0.0, -0.0, 5e-324, 1e6, 89.999, 90.0, -180.0]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**30), max_value=10**30),
)
hostile_words = st.sampled_from(
    ["abc", "", " ", "1e", "0x10", "--", "-", "1,5", "nan nan", "é", "\U0001f600", "1" * 5000]
)


# ------------------------------------------------------------------ certify: flags vs config


@in_process
@given(field=st.sampled_from(NUMBER_FIELDS), value=hostile_numbers)
def test_certify_flag_and_config_agree(field, value, capsys, tmp_path_factory) -> None:
    """The same value as a flag and as a config key: both rejected, or the same verdict."""
    tmp = tmp_path_factory.mktemp("cfg")
    as_flag = run(capsys, "certify", *FAST, f"{field.flag}={flag_text(value)}", "--json")
    config = tmp / "c.toml"
    config.write_text(f"{field.key} = {toml_text(value)}\n", encoding="utf-8")
    as_key = run(capsys, "certify", *FAST, "--config", str(config), "--json")
    for code, out, err in (as_flag, as_key):
        assert_contract(code, out, err)
    assert (as_flag[0] == 2) == (as_key[0] == 2), (as_flag, as_key)
    if as_flag[0] != 2:
        assert json.loads(as_flag[1])["verdict"] == json.loads(as_key[1])["verdict"]
    if (isinstance(value, float) and not math.isfinite(value)) or value in ALWAYS_INVALID:
        assert as_flag[0] == 2  # fails closed


@in_process
@given(
    option=st.sampled_from([f.flag for f in SCENARIO_FIELDS] + ["--grid", "--max-boxes"]),
    word=st.one_of(hostile_words, hostile_numbers.map(flag_text)),
    spaced=st.booleans(),
)
def test_certify_any_word_for_any_option(option, word, spaced, capsys) -> None:
    """``--rd -inf`` (spaced) and ``--rd=-inf`` are the same input; no word crashes."""
    argv = [option, word] if spaced else [f"{option}={word}"]
    code, out, err = run(capsys, "certify", *FAST, *argv, "--json")
    assert_contract(code, out, err)
    if spaced and not word.startswith("-"):
        assert (code == 2) == (run(capsys, "certify", *FAST, f"{option}={word}", "--json")[0] == 2)


@pytest.mark.parametrize(
    "argv",
    [
        ["--alpha", "30"],  # no abbreviations
        ["--rd", "-inf"],
        ["--rd"],
        ["--grid", "1000000000"],
        ["--max-boxes", "10" * 30],
        ["--json=yes"],
        ["--no-such-flag"],
        ["positional"],
        ["--config", "/nonexistent.toml"],
        ["--method", "sos", "--sos-file", "/nonexistent-dir/x/../"],
    ],
)
def test_certify_usage_errors_are_one_field_line(argv, capsys) -> None:
    code, out, err = run(capsys, "certify", *argv)
    assert code == 2
    assert_contract(code, out, err)


def test_no_command_and_unknown_command(capsys) -> None:
    for argv in ([], ["bogus"], ["certify", "--alpha-de", "30"]):
        code, out, err = run(capsys, *argv)
        assert code == 2
        assert_contract(code, out, err)


# ------------------------------------------------------------------ config and map files

HOSTILE_BYTES = {
    "utf16": "k1 = 1\n".encode("utf-16"),
    "latin1": 'law = "caf\xe9"\n'.encode("latin-1"),
    "binary": bytes(range(256)),
    "huge int": b"k1 = " + b"9" * 400 + b"\n",
    "huger int": b"k1 = " + b"9" * 5000 + b"\n",
    "deep": b"k1 = " + b"[" * 2000 + b"]" * 2000 + b"\n",
}


@pytest.mark.parametrize("name", HOSTILE_BYTES)
def test_hostile_config_files(name, capsys, tmp_path) -> None:
    path = tmp_path / "c.toml"
    path.write_bytes(HOSTILE_BYTES[name])
    code, out, err = run(capsys, "certify", "--config", str(path))
    assert code == 2
    assert_contract(code, out, err)


def _map_with(key: str, value: object) -> str:
    """The default map text with ``table.key`` set to the TOML literal of ``value``."""
    table, name = key.rsplit(".", 1)
    lines, section, done = [], "", False
    for line in default_map_text().splitlines():
        stripped = line.strip()
        if stripped.startswith("["):
            section = stripped.strip("[]")
        bare = stripped.lstrip("# ")
        if section == table and bare.split("=")[0].strip() == name and not done:
            line, done = f"{name} = {toml_text(value)}", True
        lines.append(line)
    assert done, key
    return "\n".join(lines) + "\n"


MAP_NUMBER_KEYS = [
    "workspace.x_min_m",
    "workspace.y_max_m",
    "plan.u_L_mps",
    "plan.goal_stop_m",
    "start.follower.x_m",
    "start.leader.theta_deg",
    "follower.u_FM_mps",
    *(f.map_key for f in NUMBER_FIELDS if f.map_key and f.map_key != "follower.gamma_deg"),
]


@in_process
@given(key=st.sampled_from(MAP_NUMBER_KEYS), value=st.sampled_from(ALWAYS_INVALID))
def test_map_numbers_fail_closed(key, value, capsys, tmp_path_factory) -> None:
    """A non-finite or huge number anywhere in a map is exit 2 naming it, nothing written.

    ``x_min_m = -1e308`` once made wall distances NaN and a follower 0.1 m from a wall was
    certified."""
    tmp = tmp_path_factory.mktemp("map")
    path = tmp / "m.toml"
    path.write_text(_map_with(key, value), encoding="utf-8")
    out_dir = tmp / "out"
    for command in (["tune", "--map"], ["check-mission", "--k1", "1", "--k2", "2", "--map"]):
        code, out, err = run(capsys, *command, str(path), "--out", str(out_dir))
        assert code == 2, err
        assert_contract(code, out, err)
        assert key.rsplit(".", 1)[1] in err
    assert not out_dir.exists()


@in_process
@given(field=st.sampled_from(NUMBER_FIELDS), value=st.sampled_from(ALWAYS_INVALID))
def test_tune_map_flag_overrides_are_validated(field, value, capsys, tmp_path_factory) -> None:
    """A scenario flag with --map overrides the map and is held to the same range."""
    out_dir = tmp_path_factory.mktemp("o") / "out"
    code, out, err = run(
        capsys, "tune", "--map", "--out", str(out_dir), f"{field.flag}={flag_text(value)}"
    )
    assert code == 2
    assert_contract(code, out, err)
    assert not out_dir.exists()


@pytest.mark.parametrize("name", ["utf16", "latin1", "binary", "huge int", "huger int"])
def test_hostile_map_files(name, capsys, tmp_path) -> None:
    path = tmp_path / "m.toml"
    data = HOSTILE_BYTES[name]
    if name in ("huge int", "huger int"):
        data = _map_with("robot.r_0_m", 0).replace("r_0_m = 0", "r_0_m = " + "9" * 400).encode()
    path.write_bytes(data)
    code, out, err = run(capsys, "tune", "--map", str(path), "--out", str(tmp_path / "o"))
    assert code == 2
    assert_contract(code, out, err)
    assert not (tmp_path / "o").exists()


def test_thousand_cell_map_is_refused(capsys, tmp_path) -> None:
    data = tomllib.loads(default_map_text())
    extra = "".join(
        f'\n[[cells]]\nname = "c{i}"\nx_min_m = {20 + i}.0\nx_max_m = {20.5 + i}\n'
        "y_min_m = 0.0\ny_max_m = 1.0\n"
        for i in range(998)
    )
    text = default_map_text().replace("x_max_m = 15.0", "x_max_m = 1100.0", 1)
    path = tmp_path / "m.toml"
    path.write_text(text + extra, encoding="utf-8")
    assert len(tomllib.loads(path.read_text())["cells"]) == len(data["cells"]) + 998
    code, out, err = run(capsys, "check-mission", "--k1", "1", "--k2", "2", "--map", str(path))
    assert code == 2 and "cells" in err
    assert_contract(code, out, err)


# ------------------------------------------------------------------ modes and outputs


@pytest.mark.parametrize(
    "argv",
    [
        ["tune", "--follower-offset", "0.1"],
        ["tune", "--follower-offset", "nan"],
        ["tune", "--out", "x"],
        ["tune", "--report", "x"],
        ["tune", "--map", "--plot", "x"],
        ["tune", "--map", "--config", "/nonexistent.toml"],
        ["tune", "--map", "--law", "foo"],
        ["tune", "--map", "--alpha-deg", "nan"],
        ["tune", "--map", "--u-fm=-1"],
        ["tune", "--map", "--follower-offset", "1e308"],
        ["tune", "--u-fm", "1e308", "--json"],
        ["check-mission", "--k1", "1e308", "--k2", "1", "--R-L", "3"],
        ["check-mission", "--k1", "1", "--k2", "1", "--R-L", "inf"],
        ["turn", "--r0", "0.2", "--rd=1e308", "--width", "1", "--next-width", "1"],
        ["turn", "--r0", "0.2", "--rd", "-inf", "--width", "1", "--next-width", "1"],
    ],
)
def test_flags_that_do_not_apply_or_are_out_of_range(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert code == 2, err
    assert_contract(code, out, err)
    assert files_under(tmp_path) == set()


def _output_cases(tmp: Path) -> dict[str, Path]:
    a_file = tmp / "a_file"
    a_file.write_text("keep\n")
    return {"file": a_file, "under a file": a_file / "sub", "dir as file": tmp}


@pytest.mark.parametrize("case", ["file", "under a file"])
@pytest.mark.parametrize("option", ["--out", "--report"])
def test_bad_output_dir_fails_before_work(case, option, capsys, tmp_path, monkeypatch) -> None:
    """ONE tune --map run per case, stopped before any work: the tuner must not be reached."""
    import viscert.cli.mission as mission

    def never(*args, **kwargs):
        raise AssertionError("the mission was computed before the outputs were checked")

    monkeypatch.setattr(mission, "tune_mission", never)
    target = _output_cases(tmp_path)[case]
    other = ["--out", str(tmp_path / "o")] if option == "--report" else []
    before = files_under(tmp_path)
    code, out, err = run(capsys, "tune", "--map", option, str(target), *other)
    assert code == 2 and option in err
    assert_contract(code, out, err)
    assert files_under(tmp_path) == before
    assert (tmp_path / "a_file").read_text() == "keep\n"


@pytest.mark.skipif(not hasattr(__import__("os"), "geteuid"), reason="POSIX permissions")
def test_read_only_output_dir_fails_before_work(capsys, tmp_path, monkeypatch) -> None:
    import os

    import viscert.cli.mission as mission

    if os.geteuid() == 0:
        pytest.skip("root writes into read-only directories: nothing to refuse")
    monkeypatch.setattr(mission, "tune_mission", lambda *a, **k: pytest.fail("work started"))
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        code, out, err = run(capsys, "tune", "--map", "--out", str(locked))
        assert code == 2
        assert_contract(code, out, err)
    finally:
        locked.chmod(0o755)


@pytest.mark.parametrize("case", ["file", "under a file", "dir as file"])
@pytest.mark.parametrize("command", [["region"], ["tune"]])
def test_bad_plot_path_fails_before_work(case, command, capsys, tmp_path, monkeypatch) -> None:
    import viscert.gains.region as region
    import viscert.gains.tuning as tuning

    monkeypatch.setattr(region, "gain_region", lambda *a, **k: pytest.fail("work started"))
    monkeypatch.setattr(tuning, "tune", lambda *a, **k: pytest.fail("work started"))
    target = _output_cases(tmp_path)[case]
    plot = target / "fig" if case == "file" else target
    before = files_under(tmp_path)
    code, out, err = run(capsys, *command, "--plot", str(plot))
    assert code == 2 and "--plot" in err
    assert_contract(code, out, err)
    assert files_under(tmp_path) == before


# ------------------------------------------------------------------ SOS certificate files


def _sos_cases() -> dict[str, bytes]:
    return {
        "utf16": '{"format": "viscert-sos/1"}'.encode("utf-16"),
        "latin1": '{"format": "caf\xe9"}'.encode("latin-1"),
        "binary": bytes(range(256)),
        "deep": b"[" * 100_000 + b"]" * 100_000,
        "not an object": b"[1, 2]",
        "empty": b"",
        "degree 1000": json.dumps(
            {
                "format": "viscert-sos/1",
                "scenario": {"alpha": 0.5},
                "degree": 1000,
                "k1": "2/1",
                "k2": "1/1",
                "conditions": [],
            }
        ).encode(),
        "huge rational": b'{"format": "viscert-sos/1", "k1": "1e999999999"}',
        "huge int": b'{"format": "viscert-sos/1", "degree": ' + b"9" * 5000 + b"}",
    }


@pytest.mark.parametrize("name", list(_sos_cases()))
def test_hostile_sos_files(name, capsys, tmp_path) -> None:
    path = tmp_path / "c.json"
    path.write_bytes(_sos_cases()[name])
    code, out, err = run(capsys, "check-sos", str(path))
    assert code == 2, err
    assert_contract(code, out, err)


def test_sos_file_path_that_is_a_directory(capsys, tmp_path) -> None:
    code, out, err = run(capsys, "check-sos", str(tmp_path))
    assert code == 2
    assert_contract(code, out, err)


@in_process
@given(degree=st.one_of(st.integers(min_value=-(10**6), max_value=10**6), st.floats()))
def test_sos_degree_is_bounded(degree) -> None:
    from viscert.invariance.sos.certificate_file import MAX_DEGREE, MIN_DEGREE, _degree
    from viscert.models.errors import ParameterError

    valid = isinstance(degree, int) and MIN_DEGREE <= degree <= MAX_DEGREE and degree % 2 == 0
    if valid:
        assert _degree(degree) == degree
    else:
        with pytest.raises(ParameterError, match=r"^degree: got"):
            _degree(degree)


# ------------------------------------------------------------------ turn


@in_process
@given(
    option=st.sampled_from(["--r0", "--rd", "--width", "--next-width", "--follower-offset"]),
    word=st.one_of(hostile_words, hostile_numbers.map(flag_text)),
)
def test_turn_any_word(option, word, capsys) -> None:
    base = {"--r0": "0.2", "--rd": "1", "--width": "1", "--next-width": "2"}
    argv = [x for k, v in base.items() if k != option for x in (k, v)]
    code, out, err = run(capsys, "turn", *argv, f"{option}={word}", "--json")
    assert_contract(code, out, err)


# ------------------------------------------------------------------ fail closed, overrides


def test_map_checks_fail_closed_on_nan_distances() -> None:
    """The false certificate of issue 10: a -1e308 coordinate (built by hand, past the reader's
    bound) makes wall distances NaN; the start check must reject, not pass, NaN."""
    import dataclasses

    from viscert.models.cellmap import Pose, check_map
    from viscert.models.errors import ParameterError
    from viscert.models.map_format import default_map

    m = default_map()
    near_wall = Pose(m.start_follower.x, 0.1, m.start_follower.theta)  # 0.1 m < r_0 = 0.2
    huge = dataclasses.replace(m.cells[0], x_min=-1e308)
    bad = dataclasses.replace(
        m,
        workspace=dataclasses.replace(m.workspace, x_min=-1e308),
        cells=(huge, *m.cells[1:]),
        start_follower=near_wall,
    )
    with np.errstate(over="ignore", invalid="ignore"):  # the NaN is the point of the test
        assert math.isnan(float(bad.clearance(near_wall.x, near_wall.y)))
        with pytest.raises(ParameterError, match=r"^start\."):
            check_map(bad)
    with pytest.raises(ParameterError, match=r"^start\.follower"):  # the same start, normal map
        check_map(dataclasses.replace(m, start_follower=near_wall))


def test_map_override_applies_and_is_revalidated() -> None:
    """``tune --map --r0 X``: the flag replaces the map's value, then every map check runs."""
    import argparse

    from viscert.cli.mission import _map_overrides
    from viscert.models.errors import ParameterError
    from viscert.models.map_format import default_map

    def args(**given: object) -> argparse.Namespace:
        return argparse.Namespace(config=None, **given)

    m = default_map()
    assert _map_overrides(args(), m) == m
    changed = _map_overrides(args(r0=0.25, law="los-measured", u_fm=2.0), m)
    assert changed.scenario.formation.r_0 == 0.25 and changed.u_FM == 2.0
    assert changed.scenario.law.kind.value == "los-measured"
    assert changed.scenario.leader == m.scenario.leader  # the rest is the map's
    with pytest.raises(ParameterError, match=r"^rd: got"):  # 2 r_0 > r_d = 1.5
        _map_overrides(args(r0=0.8), m)
    with pytest.raises(ParameterError, match=r"^plan\.u_L_mps"):  # u_L = 0.3 > u_LM
        _map_overrides(args(u_lm=0.2), m)


def test_params_file_name_taken_by_a_directory_fails_before_work(capsys, tmp_path, monkeypatch):
    import viscert.cli.mission as mission

    monkeypatch.setattr(mission, "tune_mission", lambda *a, **k: pytest.fail("work started"))
    (tmp_path / "certified_params.yaml").mkdir()
    code, out, err = run(capsys, "tune", "--map", "--out", str(tmp_path))
    assert code == 2 and "certified_params.yaml" in err
    assert_contract(code, out, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["certified_params.yaml"]
