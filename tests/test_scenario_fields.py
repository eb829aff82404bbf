"""The one field table of :class:`Scenario`: every other form is derived from it, and the
names users' scripts rely on (flags, config keys, map keys, JSON keys) are unchanged."""

from __future__ import annotations

import argparse
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from viscert.cli.certify import BOOL_KEYS, CHOICE_KEYS, FLOAT_KEYS, default_settings
from viscert.cli.scenario_options import add_scenario_options
from viscert.invariance.certificate import scenario_json
from viscert.models import symbols
from viscert.models.errors import ParameterError
from viscert.models.map_format import SCENARIO_KEYS, default_map
from viscert.models.parameters import (
    FIELDS,
    SCENARIO_FIELDS,
    LawKind,
    Scenario,
    default_scenario,
    model_value,
    user_value,
)

#: The names as they were typed by hand before the table (the oracle: users' scripts).
JSON_NAMES = (
    "alpha",
    "L_s",
    "r_0",
    "r_d",
    "u_LM",
    "w_LM",
    "forward_only",
    "k1",
    "k2",
    "law",
    "gamma",
    "include_collision",
    # issue 11: the time model (names fixed by the issue)
    "sample_period",
    "latency",
    "range_noise",
    "bearing_noise",
)
FLAGS = (
    "--alpha-deg",
    "--range",
    "--r0",
    "--rd",
    "--u-lm",
    "--w-lm",
    "--forward-only",
    "--k1",
    "--k2",
    "--law",
    "--gamma-deg",
    "--no-collision",
    "--sample-period",
    "--latency",
    "--range-noise",
    "--bearing-noise-deg",
)
CONFIG_FLOATS = (
    "alpha_deg",
    "range",
    "rd",
    "r0",
    "u_lm",
    "w_lm",
    "k1",
    "k2",
    "gamma_deg",
    "sample_period",
    "latency",
    "range_noise",
    "bearing_noise_deg",
)
MAP_KEYS = {
    "alpha": "sensor.alpha_deg",
    "L_s": "sensor.L_s_m",
    "r_0": "robot.r_0_m",
    "r_d": "formation.r_d_m",
    "u_LM": "leader.u_LM_mps",
    "w_LM": "leader.w_LM_radps",
    "forward_only": "leader.forward_only",
    "k1": "follower.k1_per_s",
    "k2": "follower.k2_per_s",
    "law": "follower.law",
    "gamma": "follower.gamma_deg",
    "sample_period": "follower.sample_period_s",
    "latency": "follower.latency_s",
    "range_noise": "follower.range_noise_m",
    "bearing_noise": "follower.bearing_noise_deg",
}


def test_names_are_those_users_rely_on() -> None:
    assert tuple(f.name for f in SCENARIO_FIELDS) == JSON_NAMES
    assert tuple(f.flag for f in SCENARIO_FIELDS) == FLAGS
    assert set(FLOAT_KEYS) == set(CONFIG_FLOATS)
    assert BOOL_KEYS == ("forward_only", "no_collision")
    assert CHOICE_KEYS["law"] == ("los", "fixed", "los-measured")
    assert SCENARIO_KEYS == MAP_KEYS
    assert tuple(scenario_json(default_scenario())) == JSON_NAMES


def test_symbol_values_follow_the_symbol_order() -> None:
    names = tuple(default_scenario().symbol_values())
    assert names == tuple(s.name for s in symbols.SCENARIO)


def test_cli_options_are_the_table() -> None:
    p = argparse.ArgumentParser()
    add_scenario_options(p)
    flags = {s for a in p._actions for s in a.option_strings}
    assert set(FLAGS) <= flags
    args = p.parse_args([])
    assert all(getattr(args, f.key) is None for f in SCENARIO_FIELDS)


def test_defaults_agree_everywhere() -> None:
    """The CLI defaults (user units) build the default scenario exactly."""
    settings = default_settings()
    values = {f.name: model_value(f.name, settings[f.key]) for f in SCENARIO_FIELDS}
    assert Scenario.from_dict(values) == default_scenario()
    assert default_scenario().sensor.alpha == math.radians(30.0)


def test_default_map_scenario_round_trips() -> None:
    sc = default_map().scenario
    assert Scenario.from_dict(sc.to_dict()) == sc


@given(
    alpha_deg=st.floats(min_value=1.0, max_value=60.0),  # r_d = 1.5 < 4 cos(alpha)
    gamma_deg=st.floats(min_value=-179.0, max_value=180.0),
    law=st.sampled_from([k.value for k in LawKind]),
    collide=st.booleans(),
)
def test_dict_round_trip(alpha_deg: float, gamma_deg: float, law: str, collide: bool) -> None:
    d = default_scenario().to_dict()
    d.update(alpha=math.radians(alpha_deg), gamma=math.radians(gamma_deg), law=law)
    d["include_collision"] = collide
    sc = Scenario.from_dict(d)
    assert sc.to_dict() == d
    assert user_value("include_collision", d["include_collision"]) is (not collide)
    assert user_value("alpha", d["alpha"]) == pytest.approx(alpha_deg, rel=1e-15)


@pytest.mark.parametrize("field", [f for f in SCENARIO_FIELDS if f.high is not None])
def test_upper_limits_are_enforced(field) -> None:
    """Just above each upper end is rejected, naming the field (resource limits)."""
    d = default_scenario().to_dict()
    d[field.name] = math.nextafter(field.high * field.scale, math.inf)
    with pytest.raises(ParameterError) as info:
        Scenario.from_dict(d)
    assert info.value.field in (field.name, "r_d")  # r_d is checked against L_s and r_0


def test_missing_and_unknown_keys() -> None:
    d = default_scenario().to_dict()
    with pytest.raises(ParameterError, match=r"^k1: got None"):
        Scenario.from_dict({k: v for k, v in d.items() if k != "k1"})
    with pytest.raises(ParameterError, match=r"^colour: got"):
        Scenario.from_dict({**d, "colour": 1})


def test_huge_integer_is_a_parameter_error() -> None:
    with pytest.raises(ParameterError, match=r"^k1: got"):
        FIELDS["k1"].check(10**400)
