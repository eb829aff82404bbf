"""The SPEC of ``viscert sweep``: the axes of a design space and the question asked per point.

A SPEC is a TOML table::

    question = "envelope"               # certify | region | envelope
    [fixed]                             # the same value at every point
    law = "los"
    [axes]                              # one value per point from each axis (their product)
    alpha_deg = [20.0, 30.0, 40.0]
    L_s_m = { start = 3.0, stop = 5.0, num = 3 }
    [envelope]                          # the question's options (all optional)
    steps = 8

Field names are those of :data:`viscert.models.parameters.SCENARIO_FIELDS`: the ``--config``
key of ``viscert certify`` (``range``, ``w_lm``) or the last part of the map key (``L_s_m``,
``w_LM_radps``), so a field added to the table is an axis at once. Everything is checked here,
once, before any work: every point must be a valid scenario (ParameterError naming the field).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from viscert.models.errors import ParameterError
from viscert.models.parameters import FIELDS, SCENARIO_FIELDS, Scenario, model_value
from viscert.sweep.questions import QUESTIONS, Question, question_from

#: Largest SPEC file [bytes].
MAX_SPEC_BYTES = 100_000
#: Most points of one sweep (the product of the axis lengths).
MAX_POINTS = 100_000
#: Most values of one axis.
MAX_AXIS_VALUES = 10_000
#: A ``step`` range ends at ``stop`` when within this share of a step (float steps such as 0.1).
STEP_RTOL = 1e-9
#: Range values are rounded to this many significant digits (0.3 + 0.3 is 0.6, not
#: 0.6000000000000001), so the table shows the values the user meant.
RANGE_DIGITS = 12
#: The top-level keys of a SPEC.
TOP_KEYS = ("question", "fixed", "axes", *QUESTIONS)


def _aliases() -> dict[str, str]:
    """Every accepted name of a field -> its ``--config`` key (the table's column name)."""
    names: dict[str, str] = {}
    for f in SCENARIO_FIELDS:
        names[f.key] = f.key
        if f.map_key is not None:
            names[f.map_key.rpartition(".")[2]] = f.key
    return names


#: Accepted field names (config keys and map-key tails) -> config key.
FIELD_NAMES: dict[str, str] = _aliases()
#: Config key -> its field.
BY_KEY = {f.key: f for f in SCENARIO_FIELDS}


@dataclass(frozen=True)
class Point:
    """One point of the sweep: its position in the product and every field's user value."""

    index: int
    values: tuple[tuple[str, object], ...]  # (config key, user value), in the table's order

    def scenario(self) -> Scenario:
        return scenario_of(dict(self.values))


@dataclass(frozen=True)
class SweepSpec:
    """A validated SPEC: fixed values, axes (config key -> values) and the question."""

    fixed: tuple[tuple[str, object], ...]
    axes: tuple[tuple[str, tuple[object, ...]], ...]
    question: Question

    @property
    def size(self) -> int:
        return math.prod(len(values) for _, values in self.axes)

    def points(self) -> Iterator[Point]:
        """The points in a fixed order: the product of the axes, the first axis slowest."""
        base = {f.key: f.default for f in SCENARIO_FIELDS} | dict(self.fixed)
        names = [key for key, _ in self.axes]
        for index, combo in enumerate(itertools.product(*(v for _, v in self.axes))):
            values = base | dict(zip(names, combo, strict=True))
            yield Point(index, tuple((f.key, values[f.key]) for f in SCENARIO_FIELDS))

    def digest(self) -> str:
        """What a row depends on beyond its point: the question and its options."""
        text = json.dumps(self.question.settings(), sort_keys=True, separators=(",", ":"))
        return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def scenario_of(values: Mapping[str, object]) -> Scenario:
    """The scenario of user values by config key; errors name the key (``rd``), not ``r_d``."""
    try:
        return Scenario.from_dict(
            {f.name: model_value(f.name, values[f.key]) for f in SCENARIO_FIELDS}
        )
    except ParameterError as err:
        key = FIELDS[err.field].key if err.field in FIELDS else err.field
        raise ParameterError(key, values.get(key, err.got), err.expected) from err


def checked_value(where: str, key: str, value: object) -> object:
    """``value`` of the field with config key ``key`` if of the right type and range."""
    f = BY_KEY[key]
    if f.kind is float:
        return float(f.check(value, user_unit=True, where=where))
    if f.kind is bool:
        if not isinstance(value, bool):
            raise ParameterError(where, value, "true or false")
        return value
    if f.kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(where, value, "an integer: " + f.expected())
        f.check(value, user_unit=True, where=where)
        return value
    if f.kind is str:
        if value not in f.choices:
            raise ParameterError(where, value, "one of " + ", ".join(f.choices))
        return value
    raise ParameterError(where, value, f"a value of a field kind the sweep knows, not {f.kind}")


def field_key(where: str, name: object) -> str:
    if not isinstance(name, str) or name not in FIELD_NAMES:
        raise ParameterError(
            where, name, "a scenario field (one of " + ", ".join(FIELD_NAMES) + ")"
        )
    return FIELD_NAMES[name]


def axis_values(where: str, key: str, given: object) -> tuple[object, ...]:
    """The values of one axis: a non-empty list, or a range table of a float field."""
    if isinstance(given, list):
        values = given
    elif isinstance(given, dict):
        if BY_KEY[key].kind is not float:
            raise ParameterError(where, given, "a list of values (a range needs a number field)")
        values = _range(where, given)
    else:
        raise ParameterError(
            where, given, "a list or a range {start, stop, num} / {start, stop, step}"
        )
    if not values or len(values) > MAX_AXIS_VALUES:
        raise ParameterError(where, f"{len(values)} values", f"1 to {MAX_AXIS_VALUES} values")
    out = tuple(checked_value(f"{where}[{k}]", key, v) for k, v in enumerate(values))
    if len(set(out)) != len(out):
        raise ParameterError(where, list(out), "distinct values")
    return out


def _range(where: str, table: dict[str, Any]) -> list[float]:
    """``{start, stop, num}`` (num values, both ends included) or ``{start, stop, step}``."""
    keys = set(table)
    if keys not in ({"start", "stop", "num"}, {"start", "stop", "step"}):
        raise ParameterError(where, table, "the keys start, stop and num (or start, stop and step)")
    start = _number(f"{where}.start", table["start"])
    stop = _number(f"{where}.stop", table["stop"])
    if "num" in table:
        num = table["num"]
        if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_AXIS_VALUES:
            raise ParameterError(f"{where}.num", num, f"an integer in [1, {MAX_AXIS_VALUES}]")
        if num == 1:
            if start != stop:
                raise ParameterError(f"{where}.num", num, "at least 2 when start != stop")
            return [start]
        return [_round(start + (stop - start) * k / (num - 1)) for k in range(num - 1)] + [stop]
    step = _number(f"{where}.step", table["step"])
    if not step > 0.0 or stop < start:
        raise ParameterError(f"{where}.step", step, "a number > 0 with start <= stop")
    count = math.floor((stop - start) / step * (1.0 + STEP_RTOL) + STEP_RTOL) + 1
    if count > MAX_AXIS_VALUES:
        raise ParameterError(where, f"{count} values", f"at most {MAX_AXIS_VALUES} values")
    return [_round(start + k * step) for k in range(count)]


def _round(value: float) -> float:
    return float(f"{value:.{RANGE_DIGITS}g}")


def _number(where: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ParameterError(where, value, "a finite number")
    return float(value)


def parse_spec(table: Mapping[str, Any]) -> SweepSpec:
    """The validated SPEC of a TOML table (ParameterError naming the bad key)."""
    unknown = sorted(set(table) - set(TOP_KEYS))
    if unknown:
        raise ParameterError(
            unknown[0], table[unknown[0]], "a SPEC key (" + ", ".join(TOP_KEYS) + ")"
        )
    name = table.get("question", "certify")
    if name not in QUESTIONS:
        raise ParameterError("question", name, "one of " + ", ".join(QUESTIONS))
    for other in QUESTIONS:
        if other != name and other in table:
            raise ParameterError(other, table[other], f"no [{other}] options with question {name}")
    question = question_from(name, _table(table.get(name, {}), name))
    fixed = _fields(_table(table.get("fixed", {}), "fixed"), "fixed")
    axes_table = _table(table.get("axes", {}), "axes")
    axes: dict[str, tuple[object, ...]] = {}
    for given, values in axes_table.items():
        key = field_key(f"axes.{given}", given)
        if key in axes or key in fixed:
            raise ParameterError(f"axes.{given}", values, f"{key} given once (as an axis or fixed)")
        axes[key] = axis_values(f"axes.{given}", key, values)
    for key in question.chooses:
        given = fixed.get(key, axes.get(key))
        if given is not None:
            where = "fixed" if key in fixed else "axes"
            raise ParameterError(f"{where}.{key}", given, f"no {key}: question {name} sets it")
    spec = SweepSpec(
        tuple((f.key, fixed[f.key]) for f in SCENARIO_FIELDS if f.key in fixed),
        tuple(axes.items()),
        question,
    )
    if spec.size > MAX_POINTS:
        raise ParameterError("axes", f"{spec.size} points", f"at most {MAX_POINTS} points")
    for point in spec.points():  # every point a valid scenario: the error names the point
        try:
            question.check(point.scenario())
        except ParameterError as err:
            at = ", ".join(f"{k}={v!r}" for k, v in point.values if k in axes)
            where = f" (at the point {at})" if at else ""
            raise ParameterError(err.field, err.got, err.expected + where) from err
    return spec


def _table(value: object, key: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ParameterError(key, value, f"a table ([{key}])")
    return value


def _fields(table: Mapping[str, Any], where: str) -> dict[str, object]:
    out: dict[str, object] = {}
    for given, value in table.items():
        key = field_key(f"{where}.{given}", given)
        if key in out:
            raise ParameterError(f"{where}.{given}", value, f"{key} given once")
        out[key] = checked_value(f"{where}.{given}", key, value)
    return out


def read_spec(path: str) -> SweepSpec:
    """The validated SPEC of a TOML file (ParameterError naming ``SPEC`` or the bad key)."""
    from viscert.models.map_format import read_toml

    return parse_spec(read_toml(path, "SPEC", MAX_SPEC_BYTES))
