"""Validated parameter sets: sensor, formation, leader bounds, gains and the follower law.

Every value is checked once, when it is built, and a bad one raises
:class:`viscert.models.errors.ParameterError` naming the field, the value and the allowed range.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import cast

from viscert.models.errors import ParameterError
from viscert.models.footprint import Footprint, collision_mode


class LawKind(enum.Enum):
    """Which desired position the follower law (12) tracks."""

    #: r_d on the segment L-F at distance r_d from L, with the varphidot feed-forward (12b).
    LOS = "los"
    #: a constant point of the arc V at direction gamma from straight behind L.
    FIXED = "fixed"
    #: line of sight without the feed-forward: w_F = -k2 (beta - varphi), measurable by F.
    LOS_MEASURED = "los-measured"


#: The law of every command, map and scenario that does not name one: the one a follower that
#: sees L only through its camera can run (no leader velocities). ``los`` is the paper's.
DEFAULT_LAW = LawKind.LOS_MEASURED


#: One degree in radians: the scale of the angle fields (user unit deg, model unit rad).
DEG = math.pi / 180.0


@dataclass(frozen=True)
class ScenarioField:
    """One field of :class:`Scenario`, with every name it goes by and its allowed range.

    ``name`` is the model's (the JSON key and the sympy symbol); ``flag``, ``key`` and
    ``map_key`` are the CLI option, the ``--config`` key and the TOML map key. ``default``
    (for an inverted flag: the flag's), ``low`` and ``high`` are in the *user's* unit (degrees
    for angles); ``scale`` converts that unit to the model's (radians): a model value is
    ``user value * scale``. ``low_open`` / ``high_open`` say whether the ends are excluded.
    The upper ends are resource limits as much as physics: past them no proof or replay is
    meaningful in float64 (``--k1 1e308`` ran for minutes).
    """

    name: str
    flag: str
    key: str
    map_key: str | None
    kind: type
    default: object
    help: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = True
    high_open: bool = False
    scale: float = 1.0
    choices: tuple[str, ...] = ()
    #: The option is the negation of the field (``--no-collision`` of ``include_collision``).
    inverted: bool = False
    #: A map must give the key (else ``default`` is used).
    map_required: bool = True

    def expected(self, *, user_unit: bool = True) -> str:
        """The allowed range as text, in the user's unit (or the model's)."""
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            return "one of " + ", ".join(self.choices)
        scale = 1.0 if user_unit else self.scale
        unit = self.unit if user_unit or self.scale == 1.0 else "rad"
        low = "-inf" if self.low is None else f"{self.low * scale:g}"
        high = "inf" if self.high is None else f"{self.high * scale:g}"
        left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
        return f"a finite real number in {left}{low}, {high}{right}" + (f" {unit}" if unit else "")

    def check(self, value: object, *, user_unit: bool = False, where: str | None = None) -> float:
        """``value`` as a float if it is a real number in range (model unit unless
        ``user_unit``), else ParameterError naming ``where`` (default: ``name``)."""
        where = self.name if where is None else where
        number = _finite(where, value, self.expected(user_unit=user_unit))
        scale = 1.0 if user_unit else self.scale
        low = None if self.low is None else self.low * scale
        high = None if self.high is None else self.high * scale
        if low is not None and (number < low or (self.low_open and number == low)):
            raise ParameterError(where, value, self.expected(user_unit=user_unit))
        if high is not None and (number > high or (self.high_open and number == high)):
            raise ParameterError(where, value, self.expected(user_unit=user_unit))
        return number


#: Upper ends of the lengths [m], leader speed [m/s] and turn rate [rad/s] bounds and gains
#: [1/s]: far past any robot, even in millimetres (the notebooks rescale units by 1000), yet
#: far from float64 overflow (1e308 ran for minutes or produced NaN).
MAX_LENGTH_M = 1e6
MAX_SPEED_MPS = 1e6
MAX_RATE_RADPS = 1e6
MAX_GAIN_PER_S = 1e6
#: Upper end of the sample period and the latency [s]: an hour, far past any control loop.
MAX_PERIOD_S = 3600.0
#: Upper end of the bearing noise bound [deg]: a quarter turn (alpha < 90 deg already fails).
MAX_BEARING_NOISE_DEG = 90.0

#: The one table of the scenario fields: the dict/JSON form, the CLI option table, the
#: ``--config`` keys, the map keys and the symbol values are all derived from it.
SCENARIO_FIELDS: tuple[ScenarioField, ...] = (
    ScenarioField(
        "alpha",
        "--alpha-deg",
        "alpha_deg",
        "sensor.alpha_deg",
        float,
        30.0,
        "half angle of view alpha",
        "deg",
        0.0,
        90.0,
        high_open=True,
        scale=DEG,
    ),
    ScenarioField(
        "L_s",
        "--range",
        "range",
        "sensor.L_s_m",
        float,
        4.0,
        "sensor range L_s",
        "m",
        0.0,
        MAX_LENGTH_M,
    ),
    ScenarioField(
        "r_0",
        "--r0",
        "r0",
        "robot.r_0_m",
        float,
        0.2,
        "robot radius r_0",
        "m",
        0.0,
        MAX_LENGTH_M,
    ),
    ScenarioField(
        "r_d",
        "--rd",
        "rd",
        "formation.r_d_m",
        float,
        1.5,
        "desired distance r_d",
        "m",
        0.0,
        MAX_LENGTH_M,
    ),
    ScenarioField(
        "u_LM",
        "--u-lm",
        "u_lm",
        "leader.u_LM_mps",
        float,
        0.5,
        "leader speed bound u_LM",
        "m/s",
        0.0,
        MAX_SPEED_MPS,
    ),
    ScenarioField(
        "w_LM",
        "--w-lm",
        "w_lm",
        "leader.w_LM_radps",
        float,
        0.3,
        "leader turn-rate bound w_LM",
        "rad/s",
        0.0,
        MAX_RATE_RADPS,
        low_open=False,
    ),
    ScenarioField(
        "forward_only",
        "--forward-only",
        "forward_only",
        "leader.forward_only",
        bool,
        False,
        "0 <= u_L <= u_LM",
        map_required=False,
    ),
    ScenarioField(
        "k1",
        "--k1",
        "k1",
        "follower.k1_per_s",
        float,
        2.0,
        "speed gain k1",
        "1/s",
        0.0,
        MAX_GAIN_PER_S,
    ),
    ScenarioField(
        "k2",
        "--k2",
        "k2",
        "follower.k2_per_s",
        float,
        2.0,
        "heading gain k2",
        "1/s",
        0.0,
        MAX_GAIN_PER_S,
    ),
    ScenarioField(
        "law",
        "--law",
        "law",
        "follower.law",
        str,
        DEFAULT_LAW.value,
        "follower law",
        choices=tuple(k.value for k in LawKind),
        map_required=False,
    ),
    ScenarioField(
        "gamma",
        "--gamma-deg",
        "gamma_deg",
        "follower.gamma_deg",
        float,
        0.0,
        "fixed law: direction of the desired position from straight behind L",
        "deg",
        -180.0,
        180.0,
        scale=DEG,
        map_required=False,
    ),
    ScenarioField(
        "include_collision",
        "--no-collision",
        "no_collision",
        None,
        bool,
        False,
        "drop h3 = 2 r_0 - r <= 0",
        inverted=True,
    ),
    # The time model of the robot's controller (issue 11): zero for all four is continuous time.
    ScenarioField(
        "sample_period",
        "--sample-period",
        "sample_period",
        "follower.sample_period_s",
        float,
        0.0,
        "sample period T_S of the zero-order hold (0: continuous time)",
        "s",
        0.0,
        MAX_PERIOD_S,
        low_open=False,
        map_required=False,
    ),
    ScenarioField(
        "latency",
        "--latency",
        "latency",
        "follower.latency_s",
        float,
        0.0,
        "latency TAU from a measurement to its command",
        "s",
        0.0,
        MAX_PERIOD_S,
        low_open=False,
        map_required=False,
    ),
    ScenarioField(
        "range_noise",
        "--range-noise",
        "range_noise",
        "follower.range_noise_m",
        float,
        0.0,
        "bound E_R of the range measurement error",
        "m",
        0.0,
        MAX_LENGTH_M,
        low_open=False,
        map_required=False,
    ),
    ScenarioField(
        "bearing_noise",
        "--bearing-noise-deg",
        "bearing_noise_deg",
        "follower.bearing_noise_deg",
        float,
        0.0,
        "bound E_PHI of the bearing measurement error",
        "deg",
        0.0,
        MAX_BEARING_NOISE_DEG,
        low_open=False,
        scale=DEG,
        map_required=False,
    ),
)
#: The fields of :class:`TimeModel`; a scenario dict may leave them out (then 0: continuous
#: time), so that certificates and files written before they existed still read.
TIME_FIELDS: tuple[str, ...] = ("sample_period", "latency", "range_noise", "bearing_noise")
#: The table by model name.
FIELDS: dict[str, ScenarioField] = {f.name: f for f in SCENARIO_FIELDS}


def _finite(name: str, value: object, expected: str = "a finite real number") -> float:
    """Return ``value`` as float, or raise when it is not a finite real number.

    A huge int (a 400-digit TOML integer) is not a float64 and is rejected, not an
    OverflowError.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(name, value, expected)
    try:
        number = float(value)
    except OverflowError:
        raise ParameterError(name, value, expected) from None
    if not math.isfinite(number):
        raise ParameterError(name, value, expected)
    return number


def _positive(name: str, value: float) -> float:
    number = _finite(name, value)
    if not number > 0.0:
        raise ParameterError(name, value, "a number > 0")
    return FIELDS[name].check(number)


@dataclass(frozen=True)
class Sensor:
    """Camera of F: half angle of view ``alpha`` in (0, pi/2) [rad] and range ``L_s`` > 0 [m]."""

    alpha: float
    L_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "alpha", FIELDS["alpha"].check(self.alpha))
        object.__setattr__(self, "L_s", _positive("L_s", self.L_s))

    @property
    def front_distance(self) -> float:
        """L_s cos(alpha): the distance from F to the front edge of the cone of view (8)."""
        return self.L_s * math.cos(self.alpha)


@dataclass(frozen=True)
class Formation:
    """Robot radius ``r_0`` and desired distance ``r_d``; checked against the sensor."""

    r_0: float
    r_d: float
    sensor: Sensor

    def __post_init__(self) -> None:
        r_0 = _positive("r_0", self.r_0)
        r_d = _finite("r_d", self.r_d)
        front = self.sensor.front_distance
        if not 2.0 * r_0 <= r_d < front:
            raise ParameterError(
                "r_d", self.r_d, f"2 r_0 <= r_d < L_s cos(alpha), i.e. in [{2 * r_0:g}, {front:g})"
            )
        object.__setattr__(self, "r_0", r_0)
        object.__setattr__(self, "r_d", r_d)


@dataclass(frozen=True)
class LeaderBounds:
    """Bounds on the leader input: |u_L| <= u_LM (or 0 <= u_L <= u_LM), |w_L| <= w_LM."""

    u_LM: float
    w_LM: float
    forward_only: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "u_LM", _positive("u_LM", self.u_LM))
        object.__setattr__(self, "w_LM", FIELDS["w_LM"].check(self.w_LM))
        if not isinstance(self.forward_only, bool):
            raise ParameterError("forward_only", self.forward_only, "true or false")

    @property
    def u_L_interval(self) -> tuple[float, float]:
        """The admissible interval of u_L."""
        return (0.0, self.u_LM) if self.forward_only else (-self.u_LM, self.u_LM)


@dataclass(frozen=True)
class Gains:
    """Follower gains k1 > 0 (speed, 12a) and k2 > 0 (heading, 12b)."""

    k1: float
    k2: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "k1", _positive("k1", self.k1))
        object.__setattr__(self, "k2", _positive("k2", self.k2))


@dataclass(frozen=True)
class FollowerLaw:
    """The follower law (12): its kind and, for ``FIXED``, the direction ``gamma`` [rad].

    ``gamma`` is measured from straight behind the leader; the desired position is
    r_d (-cos gamma, -sin gamma) in the leader frame, so 0 puts it directly behind L.
    """

    kind: LawKind = DEFAULT_LAW
    gamma: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.kind, LawKind):
            try:
                object.__setattr__(self, "kind", LawKind(self.kind))
            except ValueError as err:
                choices = ", ".join(k.value for k in LawKind)
                raise ParameterError("law", self.kind, f"one of {choices}") from err
        object.__setattr__(self, "gamma", FIELDS["gamma"].check(self.gamma))


@dataclass(frozen=True)
class TimeModel:
    """How the robot runs the law: sampled, delayed and from noisy measurements.

    ``sample_period`` T_S [s] (zero-order hold: the command computed from the measurement at
    t_k is held until the next one), ``latency`` TAU [s] (that command applies from t_k + TAU),
    ``range_noise`` E_R [m] and ``bearing_noise`` E_PHI [rad] (bounded errors of any sign and
    time variation). All zero: the continuous-time, exact-measurement loop of the paper.
    """

    sample_period: float = 0.0
    latency: float = 0.0
    range_noise: float = 0.0
    bearing_noise: float = 0.0

    def __post_init__(self) -> None:
        for name in TIME_FIELDS:
            object.__setattr__(self, name, FIELDS[name].check(getattr(self, name)))

    @property
    def continuous(self) -> bool:
        """True when all four are zero (the continuous-time certificate applies as it is)."""
        return all(getattr(self, name) == 0.0 for name in TIME_FIELDS)

    @property
    def horizon(self) -> float:
        """TAU + T_S: the largest age of the measurement behind the command in effect."""
        return self.latency + self.sample_period

    def to_json(self) -> dict[str, float]:
        """The four values in the user's units (the certificate's ``time_model`` object)."""
        return {
            "sample_period_s": self.sample_period,
            "latency_s": self.latency,
            "range_noise_m": self.range_noise,
            "bearing_noise_deg": self.bearing_noise / DEG,
        }


@dataclass(frozen=True)
class Scenario:
    """Everything a certificate is computed for.

    ``include_collision`` adds the inter-robot collision face h3 = 2 r_0 - r <= 0 to K.
    ``footprint`` (a convex polygon in F's camera frame) replaces the paper's triangle
    (alpha, L_s); it must contain the desired position (r_d, 0) in its interior and meet the
    collision circle as :func:`viscert.models.footprint.collision_mode` allows.
    """

    formation: Formation
    leader: LeaderBounds
    gains: Gains
    law: FollowerLaw = field(default_factory=FollowerLaw)
    include_collision: bool = True
    time: TimeModel = field(default_factory=TimeModel)
    footprint: Footprint | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.include_collision, bool):
            raise ParameterError("include_collision", self.include_collision, "true or false")
        if not isinstance(self.time, TimeModel):
            raise ParameterError("time", self.time, "a TimeModel")
        if self.footprint is not None:
            if not isinstance(self.footprint, Footprint):
                raise ParameterError("footprint", self.footprint, "a Footprint")
            r_d = self.formation.r_d
            if not self.footprint.contains_strictly(r_d, 0.0):
                raise ParameterError(
                    "footprint",
                    self.footprint.to_json(),
                    f"a polygon with the desired position (r_d, 0) = ({r_d:g}, 0) m inside it "
                    "(not on or outside its boundary)",
                )
            collision_mode(self.footprint, self.formation.r_0, self.include_collision)

    @property
    def collision_mode(self) -> str:
        """How h3 meets K: "off", "on" (the paper's triangle), or a footprint's "inactive" or
        "apex" (:func:`viscert.models.footprint.collision_mode`)."""
        if self.footprint is None:
            return "on" if self.include_collision else "off"
        return collision_mode(self.footprint, self.formation.r_0, self.include_collision)

    @property
    def sensor(self) -> Sensor:
        return self.formation.sensor

    def symbol_values(self) -> dict[str, float]:
        """The numeric value of every scenario symbol of :mod:`viscert.models.symbols`, by name."""
        return {
            f.name: cast(float, value)  # f.kind is float
            for f, value in zip(SCENARIO_FIELDS, self.to_dict().values(), strict=True)
            if f.kind is float and f.name not in TIME_FIELDS  # the time model is not symbolic
        }

    def to_dict(self) -> dict[str, object]:
        """Every field by model name, in model units (the JSON form of a certificate's inputs)."""
        return {f.name: _read(self, f.name) for f in SCENARIO_FIELDS}

    @classmethod
    def from_dict(cls, values: Mapping[str, object]) -> Scenario:
        """The validated scenario of :meth:`to_dict`'s form (model units, every field)."""
        missing = [
            f.name for f in SCENARIO_FIELDS if f.name not in values and f.name not in TIME_FIELDS
        ]
        if missing:
            raise ParameterError(missing[0], None, "a value (the key is missing)")
        unknown = sorted(set(values) - set(FIELDS) - {"footprint"})
        if unknown:
            raise ParameterError(unknown[0], values[unknown[0]], "a scenario field")
        v = values
        sensor = Sensor(alpha=v["alpha"], L_s=v["L_s"])  # type: ignore[arg-type]
        return cls(
            formation=Formation(r_0=v["r_0"], r_d=v["r_d"], sensor=sensor),  # type: ignore[arg-type]
            leader=LeaderBounds(v["u_LM"], v["w_LM"], v["forward_only"]),  # type: ignore[arg-type]
            gains=Gains(v["k1"], v["k2"]),  # type: ignore[arg-type]
            law=FollowerLaw(v["law"], v["gamma"]),  # type: ignore[arg-type]
            include_collision=v["include_collision"],  # type: ignore[arg-type]
            time=TimeModel(**{n: v.get(n, 0.0) for n in TIME_FIELDS}),  # type: ignore[arg-type]
            footprint=None if v.get("footprint") is None else Footprint(v["footprint"]),  # type: ignore[arg-type]
        )


def _read(scenario: Scenario, name: str) -> object:
    """The value of field ``name`` of ``scenario`` in model units (the law as its string)."""
    where = {
        "alpha": scenario.formation.sensor,
        "L_s": scenario.formation.sensor,
        "r_0": scenario.formation,
        "r_d": scenario.formation,
        "u_LM": scenario.leader,
        "w_LM": scenario.leader,
        "forward_only": scenario.leader,
        "k1": scenario.gains,
        "k2": scenario.gains,
        "gamma": scenario.law,
        "include_collision": scenario,
        **{n: scenario.time for n in TIME_FIELDS},
    }
    if name == "law":
        return scenario.law.kind.value
    return getattr(where[name], name)


def user_value(name: str, model_value: object) -> object:
    """A model value in the user's unit (radians -> degrees; the collision flag inverted)."""
    f = FIELDS[name]
    if f.inverted:
        return not model_value
    if f.kind is float:
        return float(model_value) / f.scale if f.scale != 1.0 else model_value  # type: ignore[arg-type]
    return model_value


def model_value(name: str, user: object) -> object:
    """A user-unit value (degrees, ``no_collision``) in model units; validated by the model."""
    f = FIELDS[name]
    if f.inverted:
        return not user
    if f.kind is float and f.scale != 1.0:
        return f.check(user, user_unit=True, where=f.key) * f.scale
    return user


def default_scenario() -> Scenario:
    """A formation like the paper's: 30 deg half view, 4 m range, r_d = 1.5 m.

    The law is :data:`DEFAULT_LAW` (line of sight without feed-forward). The gains k1 = 2,
    k2 = 2 are certified for it (margin -0.2347, at the far end of the side faces, where the
    speed term k1 (1 - r_d/rho) sin(alpha) pushes outward and only k2 alpha holds it: k2 = 1
    is refuted there) and for the paper's line-of-sight law. The paper gives no gains; for
    ``los``, k2 = 2 is certified with any k1 >= 1.4698 here (the front-corner closed form
    needs k1 > 1.46795: hdot2 grows with k2 and falls with k1 there), so only small k1 such
    as the pair (1, 2) fail.
    """
    return Scenario.from_dict({f.name: model_value(f.name, f.default) for f in SCENARIO_FIELDS})
