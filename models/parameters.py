"""Validated parameter sets: sensor, formation, leader bounds, gains and the follower law.

Every value is checked once, when it is built, and a bad one raises
:class:`viscert.models.errors.ParameterError` naming the field, the value and the allowed range.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from viscert.models.errors import ParameterError


def _finite(name: str, value: float) -> float:
    """Return ``value`` as float, or raise when it is not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(name, value, "a finite real number")
    number = float(value)
    if not math.isfinite(number):
        raise ParameterError(name, value, "a finite real number")
    return number


def _positive(name: str, value: float) -> float:
    number = _finite(name, value)
    if number <= 0.0:
        raise ParameterError(name, value, "a number > 0")
    return number


class LawKind(enum.Enum):
    """Which desired position the follower law (12) tracks."""

    #: r_d on the segment L-F at distance r_d from L, with the varphidot feed-forward (12b).
    LOS = "los"
    #: a constant point of the arc V at direction gamma from straight behind L.
    FIXED = "fixed"
    #: line of sight without the feed-forward: w_F = -k2 (beta - varphi), measurable by F.
    LOS_MEASURED = "los-measured"


@dataclass(frozen=True)
class Sensor:
    """Camera of F: half angle of view ``alpha`` in (0, pi/2) [rad] and range ``L_s`` > 0 [m]."""

    alpha: float
    L_s: float

    def __post_init__(self) -> None:
        alpha = _finite("alpha", self.alpha)
        if not 0.0 < alpha < math.pi / 2:
            raise ParameterError("alpha", self.alpha, "a half angle in (0, pi/2) rad")
        object.__setattr__(self, "alpha", alpha)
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
        w_LM = _finite("w_LM", self.w_LM)
        if w_LM < 0.0:
            raise ParameterError("w_LM", self.w_LM, "a number >= 0")
        object.__setattr__(self, "w_LM", w_LM)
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

    kind: LawKind = LawKind.LOS
    gamma: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.kind, LawKind):
            try:
                object.__setattr__(self, "kind", LawKind(self.kind))
            except ValueError as err:
                choices = ", ".join(k.value for k in LawKind)
                raise ParameterError("law", self.kind, f"one of {choices}") from err
        gamma = _finite("gamma", self.gamma)
        if not -math.pi < gamma <= math.pi:
            raise ParameterError("gamma", self.gamma, "an angle in (-pi, pi] rad")
        object.__setattr__(self, "gamma", gamma)


@dataclass(frozen=True)
class Scenario:
    """Everything a certificate is computed for.

    ``include_collision`` adds the inter-robot collision face h3 = 2 r_0 - r <= 0 to K.
    """

    formation: Formation
    leader: LeaderBounds
    gains: Gains
    law: FollowerLaw = field(default_factory=FollowerLaw)
    include_collision: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.include_collision, bool):
            raise ParameterError("include_collision", self.include_collision, "true or false")

    @property
    def sensor(self) -> Sensor:
        return self.formation.sensor

    def symbol_values(self) -> dict[str, float]:
        """The numeric value of every scenario symbol of :mod:`viscert.models.symbols`, by name."""
        sensor = self.formation.sensor
        return {
            "alpha": sensor.alpha,
            "L_s": sensor.L_s,
            "r_0": self.formation.r_0,
            "r_d": self.formation.r_d,
            "u_LM": self.leader.u_LM,
            "w_LM": self.leader.w_LM,
            "k1": self.gains.k1,
            "k2": self.gains.k2,
            "gamma": self.law.gamma,
        }


def default_scenario() -> Scenario:
    """A formation like the paper's: 30 deg half view, 4 m range, r_d = 1.5 m.

    The gains k1 = 2, k2 = 1 are certified for the line-of-sight law. The paper gives no
    gains; k2 = 2 is certified with any k1 >= 1.4698 here (the front-corner closed form needs
    k1 > 1.46795: hdot2 grows with k2 and falls with k1 there), so only small k1 such as
    the pair (1, 2) fail.
    """
    sensor = Sensor(alpha=math.radians(30.0), L_s=4.0)
    return Scenario(
        formation=Formation(r_0=0.2, r_d=1.5, sensor=sensor),
        leader=LeaderBounds(u_LM=0.5, w_LM=0.3),
        gains=Gains(k1=2.0, k2=1.0),
        law=FollowerLaw(LawKind.LOS),
    )
