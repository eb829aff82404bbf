"""The TOML map format of :mod:`viscert.models.cellmap`: the reader, the unit-suffix rules, the
scenario.

The format is quoted in ``models/data/default_map.toml``. **Units are in the key names**:
``_m`` metres, ``_deg`` degrees, ``_mps`` m/s, ``_radps`` rad/s, ``_per_s`` 1/s. A known key
with another unit suffix (``alpha_rad``) or none is an error naming the expected key; unknown
keys are errors too. Each table is read through :class:`_Table`, which records the keys asked
for, so that :meth:`_Table.done` can name the first key nobody asked for.

:func:`parse_map` builds the :class:`viscert.models.cellmap.CellMap` and runs
:func:`viscert.models.cellmap.check_map` on it: every check raises
:class:`viscert.models.errors.ParameterError` with the field path, e.g.
``cells[1].x_min_m: got 3.0, expected ...``. The public names are re-exported by
:mod:`viscert.models.cellmap`.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Literal, overload

from viscert.models.cellmap import SIDE_NORMALS, Cell, CellMap, Pose, check_map
from viscert.models.errors import ParameterError
from viscert.models.parameters import (
    MAX_RATE_RADPS,
    MAX_SPEED_MPS,
    SCENARIO_FIELDS,
    Scenario,
    model_value,
)

#: Unit suffix of a key -> what it means, for the messages.
UNITS: dict[str, str] = {
    "_m": "metres",
    "_deg": "degrees",
    "_mps": "m/s",
    "_radps": "rad/s",
    "_per_s": "1/s",
}


#: Largest magnitude of any number in a map (coordinates [m], angles [deg], speeds, gains):
#: far beyond any corridor, and small enough that no distance or area overflows float64 (a
#: -1e308 coordinate made wall distances NaN, and NaN passes every comparison).
MAX_MAP_NUMBER = 1e6
#: Largest follower actuator limit u_FM [m/s] or w_FM [rad/s] a map may state.
MAX_ACTUATOR = max(MAX_SPEED_MPS, MAX_RATE_RADPS)
#: Most cells a map may have: the wall and line-of-sight checks are quadratic in the cells.
MAX_CELLS = 64
#: Most followers a convoy map may have (each costs a certificate per cell and a replay).
MAX_FOLLOWERS = 16
#: Largest map file [bytes] read.
MAX_MAP_BYTES = 1_000_000


def _stem(key: str) -> str:
    """The key without its unit suffix."""
    for suffix in UNITS:
        if key.endswith(suffix):
            return key[: -len(suffix)]
    return key


class _Table:
    """One TOML table being read; :meth:`done` reports the keys nobody asked for."""

    def __init__(self, data: object, path: str) -> None:
        if not isinstance(data, dict):
            raise ParameterError(path or "map", data, "a table")
        self.data, self.path, self.used = data, path, set[str]()

    def field(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def _unit_twin(self, key: str) -> None:
        """Raise if ``key`` is given with another unit (or none) under a sibling name."""
        stem = _stem(key)
        if stem == key:
            return
        for other in self.data:
            if other != key and (other == stem or other.startswith(stem + "_")):
                unit = UNITS[key[len(stem) :]]
                raise ParameterError(
                    self.field(other),
                    self.data[other],
                    f"the key {key} (unit: {unit}; units are in key names)",
                )

    def get(self, key: str, *, optional: bool = False) -> object:
        self.used.add(key)
        if key not in self.data:
            self._unit_twin(key)
            if optional:
                return None
            raise ParameterError(self.field(key), None, "a value (the key is missing)")
        return self.data[key]

    @overload
    def number(self, key: str, *, optional: Literal[False] = False) -> float: ...
    @overload
    def number(self, key: str, *, optional: bool) -> float | None: ...
    def number(self, key: str, *, optional: bool = False) -> float | None:
        value = self.get(key, optional=optional)
        if value is None and optional:
            return None
        unit = UNITS.get(key[len(_stem(key)) :], "")
        expected = f"a finite number in {unit}, |x| <= {MAX_MAP_NUMBER:g}"
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(self.field(key), value, expected)
        if isinstance(value, int) and abs(value) > MAX_MAP_NUMBER:  # no float() overflow
            raise ParameterError(self.field(key), value, expected)
        number = float(value)
        if not (math.isfinite(number) and abs(number) <= MAX_MAP_NUMBER):
            raise ParameterError(self.field(key), value, expected)
        return number

    def string(self, key: str, *, default: str | None = None) -> str:
        value = self.get(key, optional=default is not None)
        value = default if value is None else value
        if not isinstance(value, str) or not value:
            raise ParameterError(self.field(key), value, "a non-empty string")
        return value

    def boolean(self, key: str, *, default: bool) -> bool:
        value = self.get(key, optional=True)
        value = default if value is None else value
        if not isinstance(value, bool):
            raise ParameterError(self.field(key), value, "true or false")
        return value

    def string_list(self, key: str) -> list[str]:
        value = self.get(key)
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise ParameterError(self.field(key), value, "a non-empty list of cell names")
        return value

    @overload
    def table(self, key: str, *, optional: Literal[False] = False) -> _Table: ...
    @overload
    def table(self, key: str, *, optional: bool) -> _Table | None: ...
    def table(self, key: str, *, optional: bool = False) -> _Table | None:
        value = self.get(key, optional=optional)
        return None if value is None else _Table(value, self.field(key))

    def table_list(self, key: str) -> list[_Table]:
        value = self.get(key)
        if not isinstance(value, list) or not value:
            raise ParameterError(self.field(key), value, "a non-empty array of tables")
        return [_Table(v, f"{self.field(key)}[{i}]") for i, v in enumerate(value)]

    def done(self) -> None:
        for key in self.data:
            if key not in self.used:
                for known in self.used:
                    self._unit_twin(known)
                raise ParameterError(
                    self.field(key),
                    self.data[key],
                    f"one of the keys {', '.join(sorted(self.used))}",
                )


#: Scenario field of viscert.models.parameters -> the map key it is read from.
SCENARIO_KEYS: dict[str, str] = {f.name: f.map_key for f in SCENARIO_FIELDS if f.map_key}
#: The tables of the scenario keys, in the order they are read.
SCENARIO_TABLES: tuple[str, ...] = ("robot", "sensor", "formation", "leader", "follower")
#: The map key of a convex camera footprint (:mod:`viscert.models.footprint`): its vertices
#: inline, in metres in F's camera frame, counter-clockwise. Inline rather than a path to a
#: footprint file, so that the map's digest covers the K its plan was certified for.
FOOTPRINT_KEY = "follower.footprint_vertices_m"


def _footprint(follower: _Table) -> tuple[tuple[float, float], ...] | None:
    """The validated vertices of ``follower.footprint_vertices_m``, or None when absent;
    ParameterError naming the key (and the vertex) for anything a footprint refuses."""
    from viscert.models.footprint import Footprint

    raw = follower.get(FOOTPRINT_KEY.split(".")[1], optional=True)
    if raw is None:
        return None
    try:
        return Footprint(raw).vertices  # type: ignore[arg-type]  # checked there
    except ParameterError as err:
        field = FOOTPRINT_KEY + err.field.removeprefix("footprint").replace(" vertex ", "[")
        field += "]" if field != FOOTPRINT_KEY else ""
        raise ParameterError(field, err.got, err.expected) from err


def _scenario(root: _Table) -> tuple[Scenario, float | None, float | None]:
    """The formation, sensor, leader-bound and follower tables as a Scenario (+ F's limits)."""
    tables = {name: root.table(name) for name in SCENARIO_TABLES}
    given: dict[str, object] = {}
    for f in SCENARIO_FIELDS:
        if f.map_key is None:
            continue
        table_name, key = f.map_key.split(".")
        table = tables[table_name]
        if f.kind is bool:
            value: object = table.boolean(key, default=bool(f.default))
        elif f.kind is str:
            value = table.string(key, default=None if f.map_required else str(f.default))
            if value not in f.choices:
                raise ParameterError(f.map_key, value, f.expected())
        else:
            value = table.number(key, optional=not f.map_required)
            value = f.default if value is None else f.check(value, user_unit=True, where=f.map_key)
        given[f.name] = value
    u_FM = tables["follower"].number("u_FM_mps", optional=True)
    w_FM = tables["follower"].number("w_FM_radps", optional=True)
    footprint = _footprint(tables["follower"])
    for table in tables.values():
        table.done()
    values: dict[str, object] = {
        f.name: model_value(f.name, given.get(f.name, f.default)) for f in SCENARIO_FIELDS
    }
    values["footprint"] = footprint
    try:
        scenario = Scenario.from_dict(values)
    except ParameterError as err:
        if err.field == "footprint":  # r_d outside it, or a collision circle it refuses
            raise ParameterError(FOOTPRINT_KEY, err.got, err.expected) from err
        raise ParameterError(SCENARIO_KEYS[err.field], given[err.field], err.expected) from err
    for key, limit in (("follower.u_FM_mps", u_FM), ("follower.w_FM_radps", w_FM)):
        if limit is not None and not 0.0 < limit <= MAX_ACTUATOR:
            raise ParameterError(key, limit, f"a number in (0, {MAX_ACTUATOR:g}]")
    return scenario, u_FM, w_FM


def parse_map(data: dict[str, Any]) -> CellMap:
    """Validate a map given as a TOML-like dict (see the module docstring for the format)."""
    root = _Table(data, "")
    name = root.string("name")
    ws = root.table("workspace")
    workspace = Cell(
        "workspace",
        ws.number("x_min_m"),
        ws.number("x_max_m"),
        ws.number("y_min_m"),
        ws.number("y_max_m"),
    )
    ws.done()
    cells = []
    items = root.table_list("cells")
    if len(items) > MAX_CELLS:
        raise ParameterError("cells", f"{len(items)} cells", f"at most {MAX_CELLS} cells")
    for item in items:
        cells.append(
            Cell(
                item.string("name"),
                item.number("x_min_m"),
                item.number("x_max_m"),
                item.number("y_min_m"),
                item.number("y_max_m"),
            )
        )
        item.done()
    plan = root.table("plan")
    names = [c.name for c in cells]
    for i, cell_name in enumerate(names):  # before the sequence is looked up by name
        if cell_name in names[:i]:
            raise ParameterError(f"cells[{i}].name", cell_name, "a name no other cell has")
    sequence = []
    for k, cell_name in enumerate(plan.string_list("sequence")):
        if cell_name not in names:
            raise ParameterError(f"plan.sequence[{k}]", cell_name, f"one of {names}")
        sequence.append(names.index(cell_name))
    goal_side = plan.string("goal_side")
    if goal_side not in SIDE_NORMALS:
        raise ParameterError("plan.goal_side", goal_side, f"one of {', '.join(SIDE_NORMALS)}")
    goal_stop, u_L, k_L = (
        plan.number("goal_stop_m"),
        plan.number("u_L_mps"),
        plan.number("k_L_per_s"),
    )
    follower_offset = plan.number("follower_offset_m", optional=True)
    plan.done()
    start = root.table("start")
    poses = []
    for who in ("leader", "follower"):
        pose = start.table(who)
        poses.append(
            Pose(pose.number("x_m"), pose.number("y_m"), math.radians(pose.number("theta_deg")))
        )
        pose.done()
    start.done()
    convoy, convoy_limits = _convoy(root)
    scenario, u_FM, w_FM = _scenario(root)
    root.done()
    cellmap = CellMap(
        name,
        workspace,
        tuple(cells),
        tuple(sequence),
        goal_side,
        goal_stop,
        poses[0],
        poses[1],
        scenario,
        u_L,
        k_L,
        u_FM,
        w_FM,
        follower_offset,
        convoy,
        convoy_limits,
    )
    check_map(cellmap)
    _check_follower_offset(cellmap)
    return cellmap


def _convoy(
    root: _Table,
) -> tuple[tuple[Pose, ...], tuple[tuple[float | None, float | None], ...]]:
    """``[convoy] followers = N``, the N - 1 ``[[convoy.start]]`` poses of F2 ... F_N (F1
    starts at ``[start.follower]``) and their optional actuator limits ``u_FM_mps``,
    ``w_FM_radps`` (lists of N - 1 positive numbers); no table: one follower, today's mission."""
    convoy = root.table("convoy", optional=True)
    if convoy is None:
        return (), ()
    n = convoy.get("followers")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_FOLLOWERS:
        raise ParameterError("convoy.followers", n, f"an integer in [1, {MAX_FOLLOWERS}]")
    poses: list[Pose] = []
    limits: tuple[tuple[float | None, float | None], ...] = ()
    if n > 1:
        items = convoy.table_list("start")
        if len(items) != n - 1:
            raise ParameterError(
                "convoy.start",
                f"{len(items)} poses",
                f"{n - 1} poses (followers 2..{n}; follower 1 starts at [start.follower])",
            )
        for item in items:
            theta = math.radians(item.number("theta_deg"))
            poses.append(Pose(item.number("x_m"), item.number("y_m"), theta))
            item.done()
        u = _limit_list(convoy, "u_FM_mps", n)
        w = _limit_list(convoy, "w_FM_radps", n)
        if u is not None or w is not None:
            limits = tuple(zip(u or [None] * (n - 1), w or [None] * (n - 1), strict=True))
    else:
        for key in ("start", "u_FM_mps", "w_FM_radps"):
            if convoy.get(key, optional=True) is not None:
                raise ParameterError(f"convoy.{key}", convoy.data[key], "none with followers = 1")
    convoy.done()
    return tuple(poses), limits


def _limit_list(convoy: _Table, key: str, n: int) -> list[float] | None:
    """An optional list of the n - 1 actuator limits of followers 2..n, each > 0."""
    value = convoy.get(key, optional=True)
    if value is None:
        return None
    unit = UNITS[key[len(_stem(key)) :]]
    expected = f"a list of {n - 1} numbers in (0, {MAX_ACTUATOR:g}] {unit} (followers 2..{n})"
    if not isinstance(value, list) or len(value) != n - 1:
        raise ParameterError(convoy.field(key), value, expected)
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ParameterError(convoy.field(key), value, expected)
        if isinstance(v, int) and abs(v) > MAX_ACTUATOR:  # no float() overflow
            raise ParameterError(convoy.field(key), value, expected)
        x = float(v)
        if not (math.isfinite(x) and 0.0 < x <= MAX_ACTUATOR):
            raise ParameterError(convoy.field(key), value, expected)
        out.append(x)
    return out


def _check_follower_offset(cellmap: CellMap) -> None:
    """plan.follower_offset_m: 0 <= Y <= half the free width of every face L leaves by."""
    check_follower_offset(cellmap, cellmap.follower_offset, "plan.follower_offset_m")


def check_follower_offset(cellmap: CellMap, y: float | None, field: str) -> None:
    """A stated offset bound Y (map key or ``--follower-offset``): 0 <= Y <= half the free
    width of every face L leaves by; the same rule wherever Y is written."""
    if y is None:
        return
    faces = [cellmap.exit_face(k) for k in range(len(cellmap.sequence) - 1)]
    half = min((f.width / 2 - cellmap.r_0 for f in faces), default=math.inf)
    if not 0.0 <= y <= half:
        raise ParameterError(field, y, f"a bound in [0, {half:g}] m (half the free width)")


def load_map(path: str | Path) -> CellMap:
    """Read and validate a TOML map file."""
    return load_map_bytes(path)[0]


def load_map_bytes(path: str | Path) -> tuple[CellMap, bytes]:
    """Read and validate a TOML map file; the map and the bytes it was read from (one read,
    so the digest is of what was validated)."""
    data = read_limited(path, "map", MAX_MAP_BYTES)
    return parse_map(toml_of_bytes(data, str(path), "map")), data


def read_toml(path: str | Path, field: str, max_bytes: int) -> dict[str, Any]:
    """The TOML table of a UTF-8 file of at most ``max_bytes``; ParameterError naming ``field``
    for an unreadable, too large, non-UTF-8 (UTF-16, Latin-1, binary) or invalid file."""
    return toml_of_bytes(read_limited(path, field, max_bytes), str(path), field)


def read_limited(path: str | Path, field: str, max_bytes: int) -> bytes:
    """The bytes of a readable file of at most ``max_bytes`` (ParameterError naming ``field``)."""
    try:
        with Path(path).open("rb") as handle:
            data = handle.read(max_bytes + 1)
    except OSError as err:
        raise ParameterError(field, str(path), f"a readable file ({err.strerror})") from err
    if len(data) > max_bytes:
        raise ParameterError(field, str(path), f"a file of at most {max_bytes} bytes")
    return data


def toml_of_bytes(data: bytes, name: str, field: str) -> dict[str, Any]:
    """The TOML table of UTF-8 ``data`` (ParameterError naming ``field`` and the file ``name``)."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ParameterError(field, name, f"a UTF-8 text file ({err.reason})") from err
    try:
        return tomllib.loads(text)
    except (ValueError, RecursionError) as err:  # TOMLDecodeError, or an int of > 4300 digits
        raise ParameterError(field, name, f"valid TOML ({err})") from err


def default_map_text() -> str:
    """The TOML text of the built-in default map (an L-shaped corridor like Fig. 6)."""
    return resources.files("viscert.models").joinpath("data/default_map.toml").read_text("utf-8")


def default_map() -> CellMap:
    """The built-in default map, used when no map is given."""
    return parse_map(tomllib.loads(default_map_text()))


def with_overrides(
    cellmap: CellMap,
    scenario: Scenario | None = None,
    *,
    u_FM: float | None = None,
    w_FM: float | None = None,
) -> CellMap:
    """``cellmap`` with another scenario and/or actuator limits, validated like a parsed map.

    The command line's scenario flags override the map's values (``tune --map --r0 0.5``);
    the result passes every check of :func:`parse_map` again, so a flag cannot bypass what the
    same value in the map would fail.
    """
    import dataclasses

    for key, limit in (("--u-fm", u_FM), ("--w-fm", w_FM)):
        if limit is not None and not 0.0 < limit <= MAX_ACTUATOR:
            raise ParameterError(key, limit, f"a number in (0, {MAX_ACTUATOR:g}]")
    changed = dataclasses.replace(
        cellmap,
        scenario=cellmap.scenario if scenario is None else scenario,
        u_FM=cellmap.u_FM if u_FM is None else u_FM,
        w_FM=cellmap.w_FM if w_FM is None else w_FM,
    )
    check_map(changed)
    _check_follower_offset(changed)
    return changed
