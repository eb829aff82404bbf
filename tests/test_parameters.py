"""Parameter validation: every invalid value is rejected once, at construction, naming its field.

Invalid values are built directly by the strategies (never filtered out of a wide range), so
each example is a genuine violation of exactly one documented bound.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import FrozenInstanceError
from typing import Any, cast

import pytest
from hypothesis import given
from hypothesis import strategies as st
from viscert.models.errors import ParameterError
from viscert.models.parameters import (
    MAX_GAIN_PER_S,
    MAX_RATE_RADPS,
    MAX_SPEED_MPS,
    FollowerLaw,
    Formation,
    Gains,
    LawKind,
    LeaderBounds,
    Scenario,
    Sensor,
    default_scenario,
)

#: A valid value of every numeric field; a test overrides one at a time.
VALID: dict[str, float] = {
    "alpha": math.radians(30.0),
    "L_s": 4.0,
    "r_0": 0.2,
    "r_d": 1.5,
    "u_LM": 0.5,
    "w_LM": 0.3,
    "k1": 1.0,
    "k2": 2.0,
    "gamma": 0.0,
}
NUMERIC_FIELDS = tuple(VALID)

#: Values that are not a finite real number, whatever the field.
NOT_FINITE_REAL: tuple[object, ...] = (
    math.nan,
    math.inf,
    -math.inf,
    "1.0",
    "",
    True,
    False,
    None,
    [1.0],
    1.0 + 0.0j,
)

# Field values past which the magnitude stops mattering.
HUGE = 1e300


def build(**overrides: object) -> Scenario:
    """A scenario from :data:`VALID` with ``overrides`` (field name -> value) applied."""
    # Any: the tests pass values of the wrong type on purpose, to see them rejected.
    v: dict[str, Any] = {**VALID, "law": LawKind.FIXED, "forward_only": False}
    v.update(overrides)
    sensor = Sensor(alpha=v["alpha"], L_s=v["L_s"])
    return Scenario(
        formation=Formation(r_0=v["r_0"], r_d=v["r_d"], sensor=sensor),
        leader=LeaderBounds(u_LM=v["u_LM"], w_LM=v["w_LM"], forward_only=v["forward_only"]),
        gains=Gains(k1=v["k1"], k2=v["k2"]),
        law=FollowerLaw(kind=v["law"], gamma=v["gamma"]),
    )


def assert_rejected(field: str, make: Callable[[], object], value: object) -> None:
    """``make()`` raises ParameterError for ``field`` carrying ``value``."""
    with pytest.raises(ParameterError) as info:
        make()
    err = info.value
    assert isinstance(err, ValueError)
    assert err.field == field
    assert err.got is value or err.got == value  # NaN arrives as the same object
    assert str(err).startswith(f"{field}: got ")
    assert "expected" in str(err)


# ---------------------------------------------------------------- invalid values, by field

below_or_at_zero = st.floats(max_value=0.0, allow_nan=False, min_value=-HUGE)
below_zero = st.floats(max_value=0.0, exclude_max=True, allow_nan=False, min_value=-HUGE)


@given(
    st.one_of(
        below_or_at_zero,
        st.floats(min_value=math.pi / 2, max_value=HUGE),
    )
)
def test_alpha_outside_open_quarter_turn(alpha: float) -> None:
    assert_rejected("alpha", lambda: build(alpha=alpha), alpha)


@given(below_or_at_zero)
def test_range_not_positive(L_s: float) -> None:
    assert_rejected("L_s", lambda: build(L_s=L_s), L_s)


@given(below_or_at_zero)
def test_robot_radius_not_positive(r_0: float) -> None:
    assert_rejected("r_0", lambda: build(r_0=r_0), r_0)


@given(st.data())
def test_desired_distance_outside_band(data: st.DataObject) -> None:
    front = Sensor(VALID["alpha"], VALID["L_s"]).front_distance
    low = 2.0 * VALID["r_0"]
    r_d = data.draw(
        st.one_of(
            st.floats(min_value=-HUGE, max_value=low, exclude_max=True),
            st.floats(min_value=front, max_value=HUGE),
        )
    )
    assert_rejected("r_d", lambda: build(r_d=r_d), r_d)


@given(below_or_at_zero)
def test_leader_speed_bound_not_positive(u_LM: float) -> None:
    assert_rejected("u_LM", lambda: build(u_LM=u_LM), u_LM)


@given(below_zero)
def test_leader_turn_rate_bound_negative(w_LM: float) -> None:
    assert_rejected("w_LM", lambda: build(w_LM=w_LM), w_LM)


@pytest.mark.parametrize("gain", ["k1", "k2"])
@given(value=below_or_at_zero)
def test_gain_not_positive(gain: str, value: float) -> None:
    assert_rejected(gain, lambda: build(**{gain: value}), value)


@given(
    st.one_of(
        st.floats(min_value=-HUGE, max_value=-math.pi),
        st.floats(min_value=math.pi, max_value=HUGE, exclude_min=True),
    )
)
def test_gamma_outside_half_open_turn(gamma: float) -> None:
    assert_rejected("gamma", lambda: build(gamma=gamma), gamma)


@given(st.text().filter(lambda name: name not in {k.value for k in LawKind}))
def test_unknown_law_name(name: str) -> None:
    assert_rejected("law", lambda: build(law=name), name)


@pytest.mark.parametrize("field", NUMERIC_FIELDS)
@pytest.mark.parametrize("value", NOT_FINITE_REAL, ids=repr)
def test_not_a_finite_real_number(field: str, value: object) -> None:
    assert_rejected(field, lambda: build(**{field: value}), value)
    with pytest.raises(ParameterError, match="a finite real number"):
        build(**{field: value})


@pytest.mark.parametrize("value", [0, 1, "yes", None, 1.0])
def test_flags_must_be_bool(value: Any) -> None:
    assert_rejected("forward_only", lambda: build(forward_only=value), value)
    scenario = build()
    assert_rejected(
        "include_collision",
        lambda: Scenario(scenario.formation, scenario.leader, scenario.gains, scenario.law, value),
        value,
    )


# ---------------------------------------------------------------- boundary values


def test_closed_ends_are_accepted_and_open_ends_rejected() -> None:
    front = Sensor(VALID["alpha"], VALID["L_s"]).front_distance
    assert build(r_d=2.0 * VALID["r_0"]).formation.r_d == 2.0 * VALID["r_0"]
    assert_rejected("r_d", lambda: build(r_d=front), front)
    assert build(gamma=math.pi).law.gamma == math.pi
    assert_rejected("gamma", lambda: build(gamma=-math.pi), -math.pi)
    assert build(w_LM=0.0).leader.w_LM == 0.0
    assert_rejected("alpha", lambda: build(alpha=math.pi / 2), math.pi / 2)


# ---------------------------------------------------------------- valid values build


@st.composite
def valid_fields(draw: st.DrawFn) -> dict[str, object]:
    """Every field inside its documented range, built directly."""
    alpha = draw(st.floats(min_value=1e-6, max_value=math.pi / 2, exclude_max=True))
    L_s = draw(st.floats(min_value=1e-3, max_value=1e3))
    front = Sensor(alpha, L_s).front_distance
    r_0 = draw(st.floats(min_value=front * 1e-3, max_value=front / 2, exclude_max=True))
    r_d = draw(st.floats(min_value=2.0 * r_0, max_value=front, exclude_max=True))
    positive = st.floats(min_value=1e-6, max_value=MAX_SPEED_MPS)
    gain = st.floats(min_value=1e-6, max_value=MAX_GAIN_PER_S)
    return {
        "alpha": alpha,
        "L_s": L_s,
        "r_0": r_0,
        "r_d": r_d,
        "u_LM": draw(positive),
        "w_LM": draw(st.floats(min_value=0.0, max_value=MAX_RATE_RADPS)),
        "k1": draw(gain),
        "k2": draw(gain),
        "gamma": draw(st.floats(min_value=-math.pi, max_value=math.pi, exclude_min=True)),
        "law": draw(st.sampled_from([*LawKind, *(k.value for k in LawKind)])),
        "forward_only": draw(st.booleans()),
    }


@given(valid_fields())
def test_valid_parameters_build_and_round_trip(fields: dict[str, object]) -> None:
    scenario = build(**fields)
    values = scenario.symbol_values()
    for name in NUMERIC_FIELDS:
        assert values[name] == fields[name]
        assert type(values[name]) is float
    assert scenario.law.kind is LawKind(fields["law"])
    lo, hi = scenario.leader.u_L_interval
    assert hi == fields["u_LM"]
    assert lo == (0.0 if fields["forward_only"] else -cast(float, fields["u_LM"]))


def test_integers_are_accepted_as_floats() -> None:
    sensor = Sensor(alpha=1, L_s=4)
    assert (sensor.alpha, sensor.L_s) == (1.0, 4.0)
    assert type(sensor.L_s) is float


def test_values_are_frozen() -> None:
    scenario = default_scenario()
    with pytest.raises(FrozenInstanceError):
        scenario.gains.k1 = 3.0  # type: ignore[misc]
