"""The SPEC of ``viscert sweep``: axes from the field table, ranges, limits, and bad input
(exit 2 naming the field, nothing written, no cluster started)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st
from viscert.cli.main import main
from viscert.models.errors import ParameterError
from viscert.models.parameters import SCENARIO_FIELDS
from viscert.sweep.spec import FIELD_NAMES, MAX_POINTS, parse_spec
from viscert.sweep.table import PARAM_COLUMNS, columns, point_key


def spec_of(text: str) -> Any:
    return parse_spec(tomllib.loads(text))


def test_points_are_the_product_first_axis_slowest_with_map_and_config_names() -> None:
    spec = spec_of(
        """
        [fixed]
        law = "los"
        k1_per_s = 3
        [axes]
        alpha_deg = [20, 30]
        L_s_m = { start = 3.0, stop = 5.0, num = 3 }
        """
    )
    points = list(spec.points())
    assert spec.size == len(points) == 6
    got = [(dict(p.values)["alpha_deg"], dict(p.values)["range"]) for p in points]
    assert got == [(a, r) for a in (20.0, 30.0) for r in (3.0, 4.0, 5.0)]
    values = dict(points[0].values)
    assert values["law"] == "los" and values["k1"] == 3.0 and values["rd"] == 1.5  # default
    assert [p.index for p in points] == list(range(6))
    assert points[0].scenario().sensor.alpha == pytest.approx(math.radians(20.0), rel=1e-15)


def test_every_field_of_the_table_is_an_axis_by_its_config_key_and_map_key() -> None:
    for f in SCENARIO_FIELDS:
        assert FIELD_NAMES[f.key] == f.key
        if f.map_key is not None:
            assert FIELD_NAMES[f.map_key.rpartition(".")[2]] == f.key
    assert tuple(f.key for f in SCENARIO_FIELDS) == PARAM_COLUMNS


def test_step_ranges_and_rounding_give_the_values_meant() -> None:
    spec = spec_of("[axes]\nw_lm = { start = 0.1, stop = 0.7, step = 0.1 }\n")
    assert [v for _, vs in spec.axes for v in vs] == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]
    spec = spec_of("[axes]\nw_lm = { start = 0.3, stop = 0.9, num = 3 }\n")
    assert [point_key(p)[PARAM_COLUMNS.index("w_lm")] for p in spec.points()] == [
        "0.3",
        "0.6",
        "0.9",
    ]


def test_the_table_columns_follow_the_question() -> None:
    assert columns(spec_of('question = "certify"'))[-6:] == (
        "verdict",
        "margin",
        "method",
        "digest",
        "spec_digest",
        "error",
    )
    envelope = spec_of('question = "envelope"\n[envelope]\nof = ["u_lm"]')
    assert envelope.question.columns == ("verdict", "u_lm_max", "u_lm_bound", "digest")
    a, b = spec_of('question = "certify"'), spec_of('[certify]\nmethod = "interval"')
    assert a.digest() != b.digest()  # the options are part of what a row depends on


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("colour = 1", "colour"),
        ('question = "tune"', "question"),
        ("[axes]\nalpha = [1.0]", "axes.alpha"),
        ("[axes]\nalpha_deg = [95.0]", "axes.alpha_deg[0]"),
        ("[axes]\nalpha_deg = [30.0, 30.0]", "axes.alpha_deg"),
        ("[axes]\nalpha_deg = []", "axes.alpha_deg"),
        ("[axes]\nalpha_deg = 30.0", "axes.alpha_deg"),
        ("[axes]\nrange = { start = 3.0, stop = 5.0 }", "axes.range"),
        ("[axes]\nrange = { start = 3.0, stop = 5.0, num = 0 }", "axes.range.num"),
        ("[axes]\nrange = { start = 5.0, stop = 3.0, step = 1.0 }", "axes.range.step"),
        ("[axes]\nrange = { start = 3.0, stop = nan, num = 2 }", "axes.range.stop"),
        ("[axes]\nlaw = { start = 1, stop = 2, num = 2 }", "axes.law"),
        ('[axes]\nlaw = ["los", "sideways"]', "axes.law[1]"),
        ("[axes]\nforward_only = [1]", "axes.forward_only[0]"),
        ("[fixed]\nrange = 4.0\n[axes]\nL_s_m = [3.0]", "axes.L_s_m"),
        ("[fixed]\nk1 = -1.0", "fixed.k1"),
        ("[fixed]\nrange = 1.0", "rd"),  # r_d = 1.5 >= L_s cos(alpha): names the point's field
        ('[axes]\nrd = [1.0, 3.9]\n[fixed]\nlaw = "los"', "rd"),
        ('question = "region"\n[axes]\nk2 = [1.0, 2.0]', "axes.k2"),
        ('question = "region"\n[fixed]\nk1 = 1.0', "fixed.k1"),
        ('question = "region"\n[region]\nk2 = 30.0', "region.k2"),
        ('question = "envelope"\n[axes]\nw_lm = [0.1, 0.2]', "axes.w_lm"),
        ('question = "envelope"\n[envelope]\nof = ["k1"]', "envelope.of"),
        ('question = "envelope"\n[envelope]\nsteps = 1000', "envelope.steps"),
        ('question = "envelope"\n[envelope]\nw_lm_max = -1.0', "envelope.w_lm_max"),
        ('question = "envelope"\n[envelope]\nu_lm_min = 2.0\nu_lm_max = 1.0', "envelope.u_lm_max"),
        ('question = "certify"\n[envelope]\nsteps = 3', "envelope"),
        ("[certify]\nmethod = 'z3'", "certify.method"),
        ("[certify]\ngrid = 1", "certify.grid"),
        ("[certify]\ncolour = 1", "certify.colour"),
        ('[certify]\nmethod = "sos"\n[fixed]\nlaw = "fixed"', "law"),
        (
            "[axes]\nk1 = { start = 1.0, stop = 2.0, num = 400 }\n"
            "k2 = { start = 1.0, stop = 2.0, num = 400 }",
            "axes",
        ),
    ],
)
def test_bad_specs_name_the_field(text: str, field: str) -> None:
    with pytest.raises(ParameterError) as info:
        spec_of(text)
    assert info.value.field == field


def test_the_point_limit_is_the_product_of_the_axes(monkeypatch: pytest.MonkeyPatch) -> None:
    import viscert.sweep.spec as spec_module

    monkeypatch.setattr(spec_module, "MAX_POINTS", 12)
    assert spec_of("[axes]\nk1 = [1.0, 2.0, 3.0]\nk2 = [1.0, 2.0, 3.0, 4.0]").size == 12
    with pytest.raises(ParameterError, match="at most 12 points"):
        spec_of("[axes]\nk1 = [1.0, 2.0, 3.0]\nk2 = [1.0, 2.0, 3.0, 4.0]\nrange = [4.0, 5.0]")


TOML_VALUES = st.recursive(
    st.none().map(lambda _: 0)
    | st.booleans()
    | st.integers(-(10**30), 10**30)
    | st.floats(allow_nan=True)
    | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(st.sampled_from(["start", "stop", "num", "step", "x"]), inner, max_size=4)
    ),
    max_leaves=10,
)
SECTIONS = st.dictionaries(
    st.sampled_from([*list(FIELD_NAMES)[:8], "of", "steps", "method", "bogus"]),
    TOML_VALUES,
    max_size=3,
)


@given(
    st.fixed_dictionaries(
        {},
        optional={
            "question": st.sampled_from(["certify", "region", "envelope", "x"]),
            "fixed": SECTIONS,
            "axes": SECTIONS,
            "envelope": SECTIONS,
            "certify": SECTIONS,
        },
    )
)
def test_hostile_specs_are_valid_or_a_parameter_error(table: dict[str, Any]) -> None:
    try:
        spec = parse_spec(table)
    except ParameterError:
        return
    assert 1 <= spec.size <= MAX_POINTS


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        (["--workers", "0"], "--workers"),
        (["--scheduler", "localhost"], "--scheduler"),
        (["--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "--workers"),
        (["--plot", "/"], "--plot"),
    ],
)
def test_bad_options_exit_2_naming_the_option_and_write_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, extra: list[str], field: str
) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text("[axes]\nk1 = [2.0, 3.0]\n", encoding="utf-8")
    out = tmp_path / "table.csv"
    code, stdout, err = run_cli(capsys, "sweep", str(spec), "--out", str(out), *extra)
    assert code == 2 and stdout == ""
    assert err.startswith(f"viscert: error: {field}: got ") and err.count("\n") == 1
    assert not out.exists()


def test_a_bad_spec_file_exits_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text("[axes]\nalpha_deg = [30.0, 120.0]\n", encoding="utf-8")
    code, _, err = run_cli(capsys, "sweep", str(spec))
    assert code == 2 and err.startswith("viscert: error: axes.alpha_deg[1]: got 120.0")
    code, _, err = run_cli(capsys, "sweep", str(tmp_path / "missing.toml"))
    assert code == 2 and err.startswith("viscert: error: SPEC: got ")


def test_an_out_table_of_another_spec_is_refused_before_any_work(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text("[axes]\nk1 = [2.0, 3.0]\n", encoding="utf-8")
    out = tmp_path / "table.csv"
    out.write_text("a,b\n1,2\n", encoding="utf-8")
    code, _, err = run_cli(capsys, "sweep", str(spec), "--out", str(out))
    assert code == 2 and err.startswith("viscert: error: --out: got ")
    assert out.read_text(encoding="utf-8") == "a,b\n1,2\n"


def test_the_shipped_example_spec_is_valid() -> None:
    from importlib import resources

    from viscert.sweep.spec import read_spec

    example = resources.files("viscert.models").joinpath("data/sweep_example.toml")
    spec = read_spec(str(example))
    assert spec.question.name == "envelope" and spec.size == 20


def test_the_cli_parser_loads_no_dask() -> None:
    """``viscert --help`` lists ``sweep`` without importing Dask (it comes with the run)."""
    from test_public_api import _fresh_modules

    loaded = _fresh_modules("import viscert.cli.main as m\nm.build_parser()")
    assert not loaded & {"dask", "distributed"}, loaded & {"dask", "distributed"}
