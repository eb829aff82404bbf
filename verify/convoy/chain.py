"""Compositional certificate of a convoy L -> F1 -> ... -> F_{N-1} (issue 14).

Each follower sees only its predecessor and runs the same law. Link i (predecessor i-1,
follower i) is certified for the leader box that link i-1 *proved* for its follower: if link
i-1 keeps its state in K for every input of its own box, its follower's (u_F, w_F) stay within
the bounds proved over K (:mod:`viscert.convoy.bounds`), which is exactly an admissible-input
box for link i. By induction from the true leader box, every certified link keeps its
predecessor in view whenever every link starts in K. The follower of link i runs its law with
its own box's u_LM (the law's feed-forward needs it; F_i knows it from the certificate).

Verdicts: the chain is CERTIFIED iff every link is. Link 1 is today's two-robot problem, so
its refutation refutes the chain; a later link's refutation only refutes the proved *outer*
box of its leader (the true inputs of F_{i-1} need not reach its corners), so the chain is
then UNKNOWN, as it is when a link is UNKNOWN or its bounds cannot be proved. The chain stops
at the first link that is not certified: no bounds are handed down past it.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from viscert.convoy.bounds import HandedDown, hand_down
from viscert.invariance.certificate import Certificate, Verdict
from viscert.models.errors import ParameterError
from viscert.models.parameters import Gains, LeaderBounds, Scenario

#: Robots of a chain: at least a leader and one follower; at most a size a report can hold
#: (every link costs a certificate and four bound proofs).
MIN_ROBOTS = 2
MAX_ROBOTS = 64
#: Box budget of each interval proof (link certificate and input bounds).
DEFAULT_MAX_BOXES = 200_000
#: --tune: turn-rate limits tried per link, as multiples of its leader's w_LM (smallest first),
#: and the speed limit as a multiple of its u_LM (:func:`_gains_for`).
TUNE_W_FACTORS = (2.0, 4.0, 8.0, 16.0, 32.0, 64.0)
TUNE_U_FACTOR = 64.0


class GainsSource(enum.StrEnum):
    """Where a link's gains come from (the JSON ``gains.source``)."""

    GIVEN = "given"
    TUNED = "tuned (viscert.gains.tune, per link)"


@dataclass(frozen=True)
class Link:
    """One link: follower ``index`` (1 = the leader's follower) behind robot ``index - 1``."""

    index: int
    leader: LeaderBounds
    gains: Gains | None  # None: tuning found no gains for this leader box
    gains_source: GainsSource
    certificate: Certificate | None
    handed_down: HandedDown | None
    reason: str

    @property
    def verdict(self) -> Verdict:
        return Verdict.UNKNOWN if self.certificate is None else self.certificate.verdict

    @property
    def certified(self) -> bool:
        """Certified, with bounds handed down (the next link can be built on it)."""
        return self.verdict is Verdict.CERTIFIED

    def failing_face(self) -> str | None:
        """The counterexample's face, else the first face not certified; None when all are."""
        if self.certificate is None:
            return None
        if self.certificate.counterexample is not None:
            return self.certificate.counterexample.face
        for face in self.certificate.faces:
            if face.verdict is not Verdict.CERTIFIED:
                return face.name
        return None


@dataclass(frozen=True)
class Chain:
    """Every link attempted, the chain's verdict and its longest certified prefix."""

    robots: int
    links: tuple[Link, ...]
    verdict: Verdict
    reason: str

    @property
    def max_certified_length(self) -> int:
        """Robots (leader included) of the longest prefix whose links are all certified."""
        count = 1
        for link in self.links:
            if not link.certified:
                break
            count += 1
        return count


def check_robots(n: object) -> int:
    """``n`` as a number of robots in [MIN_ROBOTS, MAX_ROBOTS] (ParameterError "n" else)."""
    if isinstance(n, bool) or not isinstance(n, int) or not MIN_ROBOTS <= n <= MAX_ROBOTS:
        raise ParameterError("n", n, f"an integer number of robots in [{MIN_ROBOTS}, {MAX_ROBOTS}]")
    return n


def _gains_for(
    scenario: Scenario,
    tune: bool,
    k_max: tuple[float, float],
    say: Callable[[str], None],
    caps: tuple[float | None, float | None] = (None, None),
) -> tuple[Gains | None, GainsSource, str]:
    """The link's gains: the scenario's, or tuned for its leader box ("" or why not).

    Tuned: the bounds a link hands down grow with its gains, so the largest-margin gains of
    :func:`viscert.gains.tuning.tune` alone would end the chain early. Each link asks
    ``tune`` for gains under the turn-rate limit |w_F| <= TUNE_W_FACTORS[j] * w_LM (and its
    speed limit TUNE_U_FACTOR * u_LM), the smallest factor first: the first certified result
    is the link's gains, with a small handed-down turn rate. ``caps`` (u_FM, w_FM): the
    robot's own actuator limits, never exceeded by those trial limits.
    """
    if not tune:
        return scenario.gains, GainsSource.GIVEN, ""
    from viscert.gains.tuning import tune as tune_gains

    leader, last = scenario.leader, ""
    w_ref = leader.w_LM if leader.w_LM > 0.0 else 1.0
    u_cap = (
        TUNE_U_FACTOR * leader.u_LM
        if caps[0] is None
        else min(caps[0], TUNE_U_FACTOR * leader.u_LM)
    )
    for factor in TUNE_W_FACTORS:
        w_cap = factor * w_ref if caps[1] is None else min(caps[1], factor * w_ref)
        say(f"tuning under |w_F| <= {w_cap:.6g}")
        try:
            result = tune_gains(
                scenario,
                k1_max=k_max[0],
                k2_max=k_max[1],
                u_FM=u_cap,
                w_FM=w_cap,
                progress=say,
            )
        except ParameterError as err:  # no gains in the box under this limit
            last = str(err)
            continue
        if result.certificate.verdict is Verdict.CERTIFIED:
            return Gains(result.k1, result.k2), GainsSource.TUNED, ""
        last = f"tuned gains not certified: {result.certificate.reason}"
    return None, GainsSource.TUNED, f"tuning found no certified gains: {last}"


def tune_link_gains(
    scenario: Scenario,
    k_max: tuple[float, float] = (20.0, 20.0),
    progress: Callable[[str], None] | None = None,
    *,
    caps: tuple[float | None, float | None] = (None, None),
) -> tuple[Gains | None, str]:
    """Certified gains for one link with ``scenario``'s leader box, tuned as ``--tune`` does
    (:func:`_gains_for`) under the actuator limits ``caps`` (u_FM, w_FM; None: none), or
    None and why not."""
    chosen, _, why = _gains_for(scenario, True, k_max, progress or (lambda _msg: None), caps)
    return chosen, why


def certify_chain(
    scenario: Scenario,
    n: int,
    *,
    tune: bool = False,
    gains: Sequence[Gains] | None = None,
    k_max: tuple[float, float] = (20.0, 20.0),
    max_boxes: int = DEFAULT_MAX_BOXES,
    progress: Callable[[str], None] | None = None,
) -> Chain:
    """Certify the chain of ``n`` robots link by link (module docstring).

    ``scenario`` gives the formation, the law, the true leader box (link 1's) and the gains
    of every link; ``gains`` (n - 1 of them) gives each link its own instead; ``tune``: each
    link's gains are tuned for its own leader box, in the box [0, k_max]. Every link is
    certified with the interval method.
    """
    from viscert.invariance.certify import certify

    n = check_robots(n)
    if gains is not None and (tune or len(gains) != n - 1):
        raise ParameterError("gains", len(gains), f"{n - 1} per-link gains, without tune")
    say = progress or (lambda _msg: None)
    links: list[Link] = []
    leader = scenario.leader
    for index in range(1, n):
        say(f"link {index}: leader |u| <= {leader.u_LM:.6g}, |w| <= {leader.w_LM:.6g}")
        base = dataclasses.replace(scenario, leader=leader)
        if gains is not None:
            base = dataclasses.replace(base, gains=gains[index - 1])
        chosen, source, why = _gains_for(base, tune, k_max, say)
        if chosen is None:
            links.append(Link(index, leader, chosen, source, None, None, why))
            break
        linked = dataclasses.replace(base, gains=chosen)
        cert = certify(linked, method="interval", max_boxes=max_boxes)
        if cert.verdict is not Verdict.CERTIFIED:
            links.append(Link(index, leader, chosen, source, cert, None, _why_not(cert)))
            break
        say(f"link {index}: certified; proving its follower's input bounds")
        down = hand_down(linked, max_boxes=max_boxes)
        if not down.proved:
            missing = next(b for b in down.bounds if b.value is None)
            reason = f"certified, but its follower's {missing.input} bound: {missing.reason}"
            links.append(Link(index, leader, chosen, source, cert, down, reason))
            break
        links.append(Link(index, leader, chosen, source, cert, down, cert.reason))
        if index < n - 1:
            leader = down.leader_bounds()
    verdict, reason = _chain_verdict(n, links)
    return Chain(n, tuple(links), verdict, reason)


def _why_not(cert: Certificate) -> str:
    face = next((f for f in cert.faces if f.verdict is not Verdict.CERTIFIED), None)
    where = "" if face is None else f" on face {face.name} ({face.verdict.value})"
    return f"{cert.verdict.value}{where}: {cert.reason}"


def _chain_verdict(n: int, links: list[Link]) -> tuple[Verdict, str]:
    """CERTIFIED iff all n - 1 links are (the last one's bounds are reported, not needed)."""
    last = links[-1]
    if len(links) == n - 1 and all(link.certified for link in links):
        return Verdict.CERTIFIED, f"all {n - 1} links certified"
    if last.index == 1 and last.verdict is Verdict.REFUTED:
        return Verdict.REFUTED, "link 1 (the true leader box) is refuted: " + last.reason
    return Verdict.UNKNOWN, f"link {last.index} not certified: {last.reason}"
