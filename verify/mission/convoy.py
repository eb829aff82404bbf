"""Convoy missions L -> F1 -> ... -> F_N on a corridor map (issue 14, ``[convoy] followers``).

Link 1 (F1 behind L) is today's mission, computed unchanged by :mod:`viscert.mission.tune`;
this module extends its plan to the whole convoy:

* **Links per cell.** Follower i's "leader" is follower i-1. In cell j, link i is certified
  (interval method) for the leader box that link i-1 *proves* for its follower in that cell
  (:func:`viscert.convoy.bounds.hand_down`: |u_F|, |w_F| over K for link i-1's own box), the
  compositional argument of :mod:`viscert.convoy.chain`, cell by cell: the per-cell boxes of
  link 1 are those of the mission (u_LM, w_LM(cell)). Gains: ``check-mission``'s given ones
  for every link; ``tune --map`` tunes link i's for its worst cell's box
  (:func:`viscert.convoy.chain.tune_link_gains`) and certifies them in every cell.
* **Turns.** R_L of each corner was chosen in the interval every follower shares
  (:mod:`viscert.mission.convoy_turns`); each link's interval is reported, and one that does
  not hold R_L makes the convoy UNKNOWN (the trailer model is a design aid).
* **Actuators.** Follower i >= 2's inputs stay within the bounds its link hands down, proved
  over K: the map's u_FM, w_FM hold for it if those bounds are below them.
* **Replay.** :func:`viscert.mission.convoy_replay.replay_convoy` integrates every follower
  behind its predecessor and checks h_k of every link, walls, the sight line of every link and
  the separation of every pair.

* **Tubes.** :mod:`viscert.mission.convoy_tubes` carries link 1's proved tubes down the
  chain (follower i's inputs enclosed over its tube are link i+1's leader schedule) and proves
  walls, sight lines, every pair's separation and h_k <= 0 for followers 2..N over the whole
  mission; the inputs it encloses also prove the actuator limits of followers 2..N where the
  bound over K a link hands down is too loose.

The convoy is CERTIFIED only if link 1's plan is and all of the above holds: every link
certified in every cell, every R_L in every follower's interval, the actuator limits proved
(over K or along the tubes), the replay clean and the tube proof complete. A refuted link
i >= 2 only refutes the proved *outer* box of its leader, so it makes the convoy UNKNOWN,
never REFUTED.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np
from viscert.convoy.bounds import HandedDown, hand_down
from viscert.convoy.chain import (
    DEFAULT_MAX_BOXES,
    TUNE_U_FACTOR,
    TUNE_W_FACTORS,
    tune_link_gains,
)
from viscert.invariance.certificate import Certificate, Verdict
from viscert.mission.convoy_plan import (
    ConvoyLink,
    ConvoyPlan,
    ConvoyReplay,
    ConvoyTurn,
    LinkCell,
)
from viscert.mission.convoy_replay import replay_convoy
from viscert.mission.convoy_tubes import ConvoyTubes, LinkLaw, prove_convoy_tubes
from viscert.mission.convoy_turns import link_interval
from viscert.mission.plan import MissionPlan, MissionProof
from viscert.models.cellmap import CellMap
from viscert.models.numeric import scenario_vector
from viscert.models.parameters import Gains, LeaderBounds, Scenario

Progress = Callable[[str], None]


def _certify(scenario: Scenario, cache: dict[Scenario, Certificate]) -> Certificate:
    from viscert.invariance.certify import certify

    if scenario not in cache:
        cache[scenario] = certify(scenario, method="interval", max_boxes=DEFAULT_MAX_BOXES)
    return cache[scenario]


def _why_not(cert: Certificate) -> str:
    face = next((f for f in cert.faces if f.verdict is not Verdict.CERTIFIED), None)
    where = "" if face is None else f" on face {face.name}"
    return f"{cert.verdict.value}{where}: {cert.reason}"


def convoy_links(
    cellmap: CellMap,
    plan: MissionPlan,
    *,
    gains: Sequence[Gains] | None = None,
    tune: bool = False,
    k_max: tuple[float, float] = (20.0, 20.0),
    progress: Progress | None = None,
) -> tuple[ConvoyLink, ...]:
    """Every link of the convoy in every cell (module docstring).

    ``gains``: one pair per follower 2..N (default: link 1's for every link); ``tune``: link
    i's gains tuned for its worst cell's leader box instead.
    """
    say = progress or (lambda _msg: None)
    n = cellmap.followers
    certs: dict[Scenario, Certificate] = {}
    downs: dict[Scenario, HandedDown] = {}
    first = []
    boxes: list[LeaderBounds | None] = []
    for c in plan.cells:
        scenario = c.certificate.scenario
        certs[scenario] = c.certificate
        down = None
        if c.verdict is Verdict.CERTIFIED:
            say(f"link 1, cell '{c.name}': proving F1's input bounds")
            down = downs[scenario] = hand_down(scenario, max_boxes=DEFAULT_MAX_BOXES)
        first.append(
            LinkCell(c.index, c.name, scenario.leader, c.certificate, down, c.certificate.reason)
        )
        boxes.append(_next_box(down))
    links = [ConvoyLink(1, Gains(plan.k1, plan.k2), "mission (link 1)", tuple(first))]
    base = plan.scenario
    for index in range(2, n + 1):
        given = None if gains is None else gains[index - 2]
        caps = cellmap.follower_limits(index)
        chosen, source = _link_gains(
            base, boxes, given or Gains(plan.k1, plan.k2), tune, k_max, caps
        )
        if tune and chosen is None:
            say(f"link {index}: tuning found no certified gains")
        cells, next_boxes = [], []
        for c, box in zip(plan.cells, boxes, strict=True):
            if box is None or chosen is None:
                why = source if chosen is None else f"link {index - 1} not certified here"
                cells.append(LinkCell(c.index, c.name, box, None, None, why))
                next_boxes.append(None)
                continue
            scenario = dataclasses.replace(base, leader=box, gains=chosen)
            say(f"link {index}, cell '{c.name}': |u| <= {box.u_LM:.4g}, |w| <= {box.w_LM:.4g}")
            cert = _certify(scenario, certs)
            down = None
            if cert.verdict is Verdict.CERTIFIED:
                if scenario not in downs:
                    downs[scenario] = hand_down(scenario, max_boxes=DEFAULT_MAX_BOXES)
                down = downs[scenario]
            reason = cert.reason if cert.verdict is Verdict.CERTIFIED else _why_not(cert)
            cells.append(LinkCell(c.index, c.name, box, cert, down, reason))
            next_boxes.append(_next_box(down))
        links.append(ConvoyLink(index, chosen, source, tuple(cells)))
        boxes = next_boxes
    return tuple(links)


def _next_box(down: HandedDown | None) -> LeaderBounds | None:
    """The leader box a link hands to the next one (None: its bounds are not proved)."""
    if down is None or not down.proved:
        return None
    return down.leader_bounds()


def _link_gains(
    base: Scenario,
    boxes: Sequence[LeaderBounds | None],
    given: Gains,
    tune: bool,
    k_max: tuple[float, float],
    caps: tuple[float | None, float | None],
) -> tuple[Gains | None, str]:
    """Link i's gains: ``given``, or tuned for the largest of its leader boxes under the
    map's actuator limits ``caps``."""
    if not tune:
        return given, "given"
    known = [b for b in boxes if b is not None]
    if not known:
        return None, "tuned (no leader box)"
    worst = max(known, key=lambda b: (b.w_LM, b.u_LM, not b.forward_only))
    scenario = dataclasses.replace(base, leader=worst)
    # (12a) carries -sgn(p . r1) u_LM: max |u_F| over K is at least the box's u_LM, so no
    # gains meet u_FM <= u_LM -- skip that search (it proves nothing either way).
    hopeless = caps[0] is not None and worst.u_LM >= caps[0]
    chosen, why = (None, f"u_LM = {worst.u_LM:.4g} >= u_FM") if hopeless else (None, "")
    if not hopeless and caps != (None, None):
        why = _no_gains_under(scenario, k_max, caps)
        hopeless = why is not None
    if not hopeless:
        chosen, why = tune_link_gains(scenario, k_max, caps=caps)
    if chosen is not None:
        return chosen, "tuned (worst cell)"
    if caps != (None, None):  # certified for visibility at least; the limits proof names it
        chosen, _ = tune_link_gains(scenario, k_max)
        if chosen is not None:
            return chosen, "tuned (worst cell; no certified gains within the actuator limits)"
    return None, f"tuned: {why}"


def _no_gains_under(
    scenario: Scenario, k_max: tuple[float, float], caps: tuple[float | None, float | None]
) -> str | None:
    """Why no gains in the box meet the limits ``caps`` even at the loosest trial limits of
    :func:`viscert.convoy.chain.tune_link_gains` (a tighter limit only shrinks the gain set,
    so its smaller trials would fail too); None when some do."""
    from viscert.gains.tuning import tune
    from viscert.models.errors import ParameterError

    leader = scenario.leader
    w_ref = leader.w_LM if leader.w_LM > 0.0 else 1.0
    u_cap = (
        TUNE_U_FACTOR * leader.u_LM
        if caps[0] is None
        else min(caps[0], TUNE_U_FACTOR * leader.u_LM)
    )
    w_cap = max(TUNE_W_FACTORS) * w_ref
    w_cap = w_cap if caps[1] is None else min(caps[1], w_cap)
    try:
        tune(scenario, k1_max=k_max[0], k2_max=k_max[1], u_FM=u_cap, w_FM=w_cap)
    except ParameterError as err:
        return str(err)
    return None


def convoy_turns(cellmap: CellMap, plan: MissionPlan) -> tuple[ConvoyTurn, ...]:
    """Each corner's R_L against every follower's trailer-model interval."""
    out = []
    for t in plan.turns:
        geom = t.interval.geometry
        ivs = tuple(link_interval(geom, i) for i in range(1, cellmap.followers + 1))
        out.append(ConvoyTurn(t.index, t.R_L, ivs))
    return tuple(out)


def _actuator_check(
    cellmap: CellMap, links: Sequence[ConvoyLink], tubes: ConvoyTubes | None = None
) -> list[str]:
    """Followers 2..N whose input bounds are proved neither over K (the bounds their link
    hands down) nor along the mission (the tubes' enclosures) below their limits
    (:meth:`viscert.models.cellmap.CellMap.follower_limits`)."""
    bad = []
    along = {} if tubes is None else dict(enumerate(tubes.inputs, start=2))
    for link in links[1:]:
        limits = cellmap.follower_limits(link.index)
        proved = along.get(link.index)
        if proved is not None and not _above(limits, *proved):
            continue  # the whole mission's inputs are enclosed below the limits
        found = []
        for c in link.cells:
            down = c.handed_down
            if down is None or not down.proved:
                if limits != (None, None):
                    found.append(f"follower {link.index}, cell '{c.name}': input bounds not proved")
                continue
            u = max(down.u_max or 0.0, -(down.u_min or 0.0))
            w = down.w_max or 0.0
            found += [
                f"follower {link.index}, cell '{c.name}': {msg} over K"
                for msg in _above(limits, u, w)
            ]
        if proved is not None and found:
            found.append(
                f"follower {link.index}: {'; '.join(_above(limits, *proved))} along the tubes"
            )
        bad += found
    return bad


def _above(limits: tuple[float | None, float | None], u: float, w: float) -> list[str]:
    """What of the proved bounds |u_F| <= u, |w_F| <= w exceeds the limits (u_FM, w_FM)."""
    u_FM, w_FM = limits
    out = []
    if u_FM is not None and u > u_FM:
        out.append(f"|u_F| <= {u:.4g} proved, above u_FM = {u_FM:g}")
    if w_FM is not None and w > w_FM:
        out.append(f"|w_F| <= {w:.4g} proved, above w_FM = {w_FM:g}")
    return out


def convoy_mission(
    cellmap: CellMap,
    plan: MissionPlan,
    *,
    gains: Sequence[Gains] | None = None,
    tune: bool = False,
    k_max: tuple[float, float] = (20.0, 20.0),
    progress: Progress | None = None,
) -> MissionPlan:
    """Link 1's ``plan`` extended to the map's convoy; ``plan`` itself when there is none.

    The returned plan keeps every field of link 1 and carries the :class:`ConvoyPlan` in
    ``convoy``; its verdict is the worse of link 1's and the convoy's (module docstring).
    """
    if cellmap.followers == 1:
        return plan
    say = progress or (lambda _msg: None)
    links = convoy_links(cellmap, plan, gains=gains, tune=tune, k_max=k_max, progress=say)
    turns = convoy_turns(cellmap, plan)
    say("replaying the whole convoy")
    replay = replay_convoy(cellmap, plan.trace, links)
    tubes = convoy_tubes(cellmap, plan, links, progress=say)
    convoy = _verdict(cellmap, links, turns, replay, tubes)
    return _combined(plan, convoy)


def _law(scenarios: Sequence[Scenario]) -> LinkLaw:
    """A link's law over its cells: the kind and the hull of each scenario constant."""
    vectors = np.array([scenario_vector(sc) for sc in scenarios], dtype=np.float64)
    params = tuple(zip(vectors.min(axis=0).tolist(), vectors.max(axis=0).tolist(), strict=True))
    return LinkLaw(scenarios[0].law.kind, params)


def convoy_tubes(
    cellmap: CellMap,
    plan: MissionPlan,
    links: Sequence[ConvoyLink],
    *,
    progress: Progress | None = None,
) -> ConvoyTubes:
    """The tube proof of followers 2..N (:mod:`viscert.mission.convoy_tubes`) behind link 1's
    tube: the mission's own (``offset_tube``, built from the proved leader tube), or, on a map
    without a corner, rebuilt as the mission built it (:func:`viscert.mission.turns.follower_tube`,
    deterministic)."""
    from viscert.mission.tune import LEADER_MARGIN
    from viscert.mission.turns import follower_tube

    say = progress or (lambda _msg: None)
    missing = [
        f"link {link.index}, cell '{c.name}'"
        for link in links[1:]
        for c in link.cells
        if link.gains is None or c.certificate is None
    ]
    if missing:
        return ConvoyTubes(Verdict.UNKNOWN, f"no law to enclose for {missing[0]} (not certified)")
    leader = plan.leader_tube
    if leader is None or leader.failure is not None:
        why = "none" if leader is None else leader.failure
        return ConvoyTubes(Verdict.UNKNOWN, f"no proved leader tube: {why}")
    base = dataclasses.replace(cellmap.scenario, gains=Gains(plan.k1, plan.k2))
    tube = plan.offset_tube  # the mission's own tube of F1 when it has a corner
    if tube is None:
        say("convoy tubes: link 1 (F1 behind the leader)")
        first = follower_tube(cellmap, base, plan.trace, margin=LEADER_MARGIN, leader=leader)
        if first.tube is None:
            return ConvoyTubes(Verdict.UNKNOWN, f"no tube of link 1 ({first.how})")
        tube = first.tube
    laws = [_law([base, *(c.certificate.scenario for c in plan.cells)])]
    laws += [
        _law([c.certificate.scenario for c in link.cells if c.certificate is not None])
        for link in links[1:]
    ]
    say("convoy tubes: proving walls, sight lines and separation of every robot")
    return prove_convoy_tubes(cellmap, leader, tube, laws, progress=say)


def _verdict(
    cellmap: CellMap,
    links: Sequence[ConvoyLink],
    turns: Sequence[ConvoyTurn],
    replay: ConvoyReplay,
    tubes: ConvoyTubes,
) -> ConvoyPlan:
    """The convoy's proofs and verdict (links >= 2, turns, actuators, replay, tubes)."""
    proofs: list[tuple[str, str, str]] = []
    bad_cells = [
        (link, c) for link in links[1:] for c in link.cells if c.verdict is not Verdict.CERTIFIED
    ]
    if bad_cells:
        link, c = bad_cells[0]
        detail = f"link {link.index} in cell '{c.name}': {c.reason}"
        if c.leader is not None:
            detail += f" (leader box |u| <= {c.leader.u_LM:.4g}, |w| <= {c.leader.w_LM:.4g})"
        proofs.append(("convoy_links", Verdict.UNKNOWN.value, detail))
    else:
        proofs.append(
            (
                "convoy_links",
                Verdict.CERTIFIED.value,
                f"links 2..{len(links)} certified in every cell",
            )
        )
    failing = [(t, t.failing_link()) for t in turns if t.failing_link() is not None]
    if failing:
        t, who = failing[0]
        iv = t.intervals[(who or 1) - 1]
        got = "no safe R_L" if not iv.feasible else f"[{iv.R_L_min:.4g}, {iv.R_L_max:.4g}]"
        detail = (
            f"turn {t.index}: R_L = {t.R_L} m not safe for follower {who} ({got}, trailer model)"
        )
        proofs.append(("convoy_turns", Verdict.UNKNOWN.value, detail))
    else:
        proofs.append(
            ("convoy_turns", Verdict.CERTIFIED.value, "every R_L inside every follower's interval")
        )
    limits = _actuator_check(cellmap, links, tubes)
    if all(cellmap.follower_limits(i) == (None, None) for i in range(2, cellmap.followers + 1)):
        proofs.append(("convoy_actuators", "not required", "no actuator limits in the map"))
    elif limits:
        proofs.append(("convoy_actuators", Verdict.UNKNOWN.value, "; ".join(limits)))
    else:
        how = (
            "over K"
            if not _actuator_check(cellmap, links)
            else "along the tubes where over K is loose"
        )
        proofs.append(
            (
                "convoy_actuators",
                Verdict.CERTIFIED.value,
                f"proved input bounds below the limits ({how})",
            )
        )
    if replay.problems:
        proofs.append(("convoy_replay", Verdict.UNKNOWN.value, "; ".join(replay.problems)))
    else:
        proofs.append(("convoy_replay", Verdict.CERTIFIED.value, replay.note))
    proofs.append(("convoy_tubes", tubes.verdict.value, tubes.reason))
    first_bad = next((p for p in proofs if p[1] == Verdict.UNKNOWN.value), None)
    if first_bad is None:
        verdict = Verdict.CERTIFIED
        reason = (
            f"convoy of {cellmap.followers} followers certified: every link in every cell,"
            f" every turn, the actuators and the replay; {tubes.reason}"
        )
    else:
        verdict = Verdict.UNKNOWN
        reason = f"convoy of {cellmap.followers} followers: {first_bad[0]}: {first_bad[2]}"
    return ConvoyPlan(
        cellmap.followers, tuple(links), tuple(turns), replay, tuple(proofs), verdict, reason, tubes
    )


def _combined(plan: MissionPlan, convoy: ConvoyPlan) -> MissionPlan:
    """Link 1's plan with the convoy: the worse verdict, link 1's reason first if it fails."""
    order = (Verdict.CERTIFIED, Verdict.UNKNOWN, Verdict.REFUTED)
    worst = max(plan.verdict, convoy.verdict, key=order.index)
    reason = plan.reason if plan.verdict is worst else convoy.reason
    if plan.verdict is Verdict.CERTIFIED and worst is not Verdict.CERTIFIED:
        reason = f"link 1 (leader -> F1) certified; {convoy.reason}"
    elif worst is Verdict.CERTIFIED:
        reason = f"link 1 (leader -> F1): {plan.reason}; {convoy.reason}"
    proofs = plan.proofs + tuple(MissionProof(n, s, d) for n, s, d in convoy.proofs)
    return dataclasses.replace(plan, verdict=worst, reason=reason, proofs=proofs, convoy=convoy)
