"""Per-cell certification of a corridor mission (Section IV): ``viscert tune --map``.

What is certified, and from what:

* **Turns** (18)-(19): R_L per corner is the midpoint of the sound interval of
  :func:`viscert.models.turning.turn_interval` for the follower offset bound Y of
  :mod:`viscert.mission.turns`: ``--follower-offset``, else the map's ``plan.follower_offset_m``
  (both stated assumptions), else the bound proved by box reachability of the closed loop
  from the start poses (:func:`viscert.mission.turns.prove_offsets`; it depends on the gains and,
  for later corners, on the earlier R_L, so plan -> replay -> proof is repeated until the
  proved bounds are the ones planned with), else w/2. The replay's |y_F(t*)| is reported
  beside Y and must not exceed it (a stated Y: REFUTED, assumption violated; a proved Y: a
  contradiction, UNKNOWN).
* **Leader bounds per cell**: u_LM is the map's; w_LM(cell) is the largest of the (17) turn
  rate over the proved leader tube of the cell's field phase (:mod:`viscert.mission.leader_tube`;
  if that tube fails: the rate sampled along the replay times ``LEADER_MARGIN``, a stated
  margin), u_L / R_L of every corner arc touching the cell (exact), and the rate w_LM of
  the map of the lambda_1 point turn before the exit face (exact).
* **Gains**: a larger leader box only shrinks the safe gain set, so the intersection of the
  per-cell regions is the worst cell's; :func:`viscert.gains.tuning.tune` is run once for it and the
  chosen (k1, k2) are certified for every cell with its own bounds (interval method).
* **Sampled control** (a non-zero time model, issue 11): the gains come from
  :func:`viscert.gains.sampled_tuning.tune_sampled` and every cell is certified by the
  sampled-data argument (:mod:`viscert.invariance.sampled_data`); the actuator limits are
  proved for every held command (noise included); no convex gain region is reported per
  cell; the follower tube is that of the held, delayed, noisy command
  (:mod:`viscert.mission.sampled_tube`), which proves the offsets and the whole-mission
  clearance as in continuous time (its boxes grow with TAU + T_S and the noise); the
  replay runs the follower as the robot would (:mod:`viscert.mission.sampled_replay`).
* **Plan**: CERTIFIED iff every cell is, every turn is feasible, the actuator limits are
  proved over K and the whole-mission tube proof (:mod:`viscert.mission.clearance`) holds
  (:mod:`viscert.mission.verdict`; a tube failure is UNKNOWN, naming what would help); the replay
  (:func:`viscert.mission.simulation.simulate_mission`) must then keep h_k <= 0, clear the walls,
  keep
  the line of sight, stay within the actuator limits u_FM, w_FM of the map and reach the goal
  -- a replay failure with certified parameters is reported as a contradiction (plan
  UNKNOWN), never hidden.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Mapping

import numpy as np
from viscert.gains.region import DEFAULT_K1_MAX, DEFAULT_K2_MAX, GainRegion
from viscert.invariance.certificate import Certificate, FaceResult, Verdict
from viscert.mission.clearance import ClearanceProof, prove_clearance
from viscert.mission.leader_tube import LeaderTube, leader_tube
from viscert.mission.plan import CellPlan, MissionPlan, TurnPlan
from viscert.mission.simulation import MissionTrace
from viscert.mission.turns import (
    SOURCE_NONE,
    SOURCE_PROVED,
    FollowerTube,
    OffsetProof,
    corners,
    follower_tube,
    plan_turns,
    prove_offsets,
    replay_radius,
    stated_offset,
    straight_behind,
    with_replay,
)
from viscert.mission.verdict import mission_proofs, status_of, tube_help
from viscert.models.cellmap import CellMap
from viscert.models.errors import ParameterError
from viscert.models.parameters import Gains, LeaderBounds, Scenario

#: Factor on the sampled in-cell (17) turn rate of the leader (a stated margin, not a proof).
LEADER_MARGIN = 1.25
#: Spacing [s] of the samples of the leader's rate and of the replay.
SAMPLE_DT = 0.01
#: Rates closer than this [rad/s] to a corner arc's u_L / R_L belong to the arc.
ARC_ATOL = 1e-12
#: Relative slack on the actuator limits in the replay check (float noise only).
LIMIT_RTOL = 1e-9
#: Rounds of plan -> replay -> offset proof before the proved bounds must have settled.
OFFSET_ROUNDS = 4
#: The replay's largest |w_L| may exceed the largest cell bound by this fraction (float
#: rounding of the simulated rate) before the replay counts as a leader above every bound.
REPLAY_RATE_RTOL = 1e-12

Progress = Callable[[str], None]


def leader_rates(
    trace: MissionTrace,
    cellmap: CellMap,
    R_L: Mapping[int, float],
    tube: LeaderTube | None = None,
) -> list[dict[str, float]]:
    """Per cell of the sequence: the sources of its w_LM (see the module docstring).

    The field's rate is ``field_proved`` where the leader tube enclosed that cell's field
    phase, else the sampled maximum times LEADER_MARGIN (``field_bound``, a stated margin);
    ``field_sampled`` is always reported and never used as a bound.
    """
    u, w = trace.leader_inputs[:, 0], np.abs(trace.leader_inputs[:, 1])
    arcs = [cellmap.u_L / r for r in R_L.values()]
    on_arc = np.zeros(w.shape, dtype=bool)
    for rate in arcs:
        on_arc |= np.abs(w - rate) <= ARC_ATOL
    field_samples = (u > 0.0) & ~on_arc
    out = []
    for j, cell in enumerate(cellmap.plan_cells):
        inside = field_samples & cell.contains(trace.leader[:, 0], trace.leader[:, 1])
        sampled = float(w[inside].max()) if inside.any() else 0.0
        proved = None if tube is None else tube.field_bound(j)
        sources = {"field_sampled": sampled}
        if proved is not None:
            sources["field_proved"] = proved
        else:
            sources["field_bound"] = LEADER_MARGIN * sampled
        touching = [cellmap.u_L / r for k, r in R_L.items() if j in (k, k + 1)]
        if touching:
            sources["corner_arc"] = max(touching)
        if j in R_L:  # the lambda_1 point turn happens EXIT_CAPTURE before this cell's face
            sources["point_turn"] = cellmap.scenario.leader.w_LM
        out.append(sources)
    return out


def _bound(sources: Mapping[str, float]) -> float:
    return max(v for k, v in sources.items() if k != "field_sampled")


def _cell_scenario(base: Scenario, w_LM: float, gains: Gains) -> Scenario:
    leader = LeaderBounds(base.leader.u_LM, w_LM, base.leader.forward_only)
    return dataclasses.replace(base, leader=leader, gains=gains)


def _settle(
    cellmap: CellMap,
    turns: list[TurnPlan],
    choose_gains: Callable[[float], Gains] | None,
    say: Progress,
    tuned: tuple[Gains, float] | None = None,
) -> tuple[list[TurnPlan], list[dict[str, float]], tuple[Gains, float], MissionTrace, LeaderTube]:
    """Replay with the turns' R_L until the gains cover the worst cell's w_LM.

    ``choose_gains(w_LM)`` is called whenever the worst cell's w_LM grows beyond the w_LM
    the gains were chosen for (``tuned``; None: the map's gains, never re-chosen when
    ``choose_gains`` is None). The leader's plan does not depend on F, so this takes two
    replays at most. Returns the turns with the replay's offsets, the w_LM sources per
    cell, (gains, the w_LM they were chosen for), the replay and the leader tube.
    """
    from viscert.mission.simulation import simulate_mission

    default = -math.inf if choose_gains is not None else math.inf
    gains, tuned_for = tuned or (cellmap.scenario.gains, default)
    R_L = {t.index: replay_radius(cellmap, t) for t in turns}
    for round_ in range(3):
        say(f"replay {round_ + 1}: R_L = {', '.join(f'{r:.4g}' for r in R_L.values()) or '-'}")
        scenario = dataclasses.replace(cellmap.scenario, gains=gains)
        trace = simulate_mission(cellmap, scenario, R_L=R_L, sample_dt=SAMPLE_DT)
        tube = _leader_tube(cellmap, R_L, say)
        sources = leader_rates(trace, cellmap, R_L, tube)
        worst = max(_bound(src) for src in sources)
        if choose_gains is not None and worst > tuned_for:
            tuned_for, gains = worst, choose_gains(worst)
            continue
        return with_replay(turns, trace, cellmap), sources, (gains, tuned_for), trace, tube
    raise RuntimeError("the leader's rates did not settle (is the replay deterministic?)")


def _leader_tube(cellmap: CellMap, R_L: Mapping[int, float], say: Progress) -> LeaderTube:
    """The proved leader tube for these radii (the leader's plan does not depend on F)."""
    say("enclosing the leader's plan (leader tube)")
    return _cached_tube(cellmap, tuple(sorted(R_L.items())))


@functools.lru_cache(maxsize=8)
def _cached_tube(cellmap: CellMap, radii: tuple[tuple[int, float], ...]) -> LeaderTube:
    return leader_tube(cellmap, dict(radii))


def _prove(
    cellmap: CellMap,
    gains: Gains,
    trace: MissionTrace,
    tube: LeaderTube,
    say: Progress,
    previous: FollowerTube | None = None,
) -> tuple[dict[int, OffsetProof], FollowerTube]:
    """The follower's tube for ``gains`` along the leader's plan, and the offsets it proves
    (``previous``: the tube of an earlier round, whose shared first steps are reused)."""
    say("proving the follower offsets at the corners (box reachability)")
    scenario = dataclasses.replace(cellmap.scenario, gains=gains)
    follower = follower_tube(
        cellmap,
        scenario,
        trace,
        margin=LEADER_MARGIN,
        leader=tube,
        progress=say,
        previous=previous,
    )
    return prove_offsets(cellmap, follower), follower


def _clearance(
    cellmap: CellMap, gains: Gains, tube: LeaderTube, follower: FollowerTube, say: Progress
) -> ClearanceProof:
    """Walls, sight and view over the whole mission from the two tubes."""
    say("proving clearance and line of sight over the mission (tubes)")
    scenario = dataclasses.replace(cellmap.scenario, gains=gains)
    return prove_clearance(cellmap, scenario, tube, follower.tube)


def _with_proofs(turns: list[TurnPlan], proved: Mapping[int, OffsetProof]) -> list[TurnPlan]:
    return [
        dataclasses.replace(
            t,
            proved_offset=proved[t.index].value,
            proved_offset_reason=proved[t.index].reason,
        )
        for t in turns
    ]


def _covered(turns: list[TurnPlan], proved: Mapping[int, OffsetProof]) -> bool:
    """Whether every turn planned with a proved Y used one at least the final proved bound."""
    for t in turns:
        if t.offset_source == SOURCE_PROVED:
            bound = proved[t.index].value
            if bound is None or bound > t.interval.geometry.offset:
                return False
    return True


def tune_mission(
    cellmap: CellMap,
    *,
    follower_offset: float | None = None,
    k1_max: float = DEFAULT_K1_MAX,
    k2_max: float = DEFAULT_K2_MAX,
    map_digest: str = "",
    progress: Progress | None = None,
) -> MissionPlan:
    """Choose R_L per corner and one gain pair for the mission, certify per cell, replay.

    Deterministic. Raises ParameterError for a bad ``follower_offset`` or when no gains in
    the box are safe for the worst cell (from :func:`viscert.gains.tuning.tune`).
    """
    from viscert.gains.sampled_tuning import tune_sampled
    from viscert.gains.tuning import TuneResult, tune

    turns = plan_turns(cellmap, follower_offset)  # ParameterError for a bad offset
    _require_turnable(cellmap)
    say = progress or (lambda _msg: None)
    results: dict[float, TuneResult] = {}

    def choose(w_LM: float) -> Gains:
        if w_LM not in results:
            say(f"tuning the gains for the worst cell: w_LM = {w_LM:.4g} rad/s")
            scenario = _cell_scenario(cellmap.scenario, w_LM, cellmap.scenario.gains)
            # sampled control: gains certified by the sampled-data argument
            tuner = tune if scenario.time.continuous else tune_sampled
            results[w_LM] = tuner(
                scenario,
                k1_max=k1_max,
                k2_max=k2_max,
                u_FM=cellmap.u_FM,
                w_FM=cellmap.w_FM,
                progress=say,
            )
        return Gains(results[w_LM].k1, results[w_LM].k2)

    stated = stated_offset(cellmap, follower_offset)[0] is not None
    planned: dict[int, OffsetProof] = {}
    tuned_state: tuple[Gains, float] | None = None
    earlier: FollowerTube | None = None  # the last round's tube: its shared steps are reused
    for _ in range(OFFSET_ROUNDS):
        turns = plan_turns(cellmap, follower_offset, None, planned)
        turns, sources, tuned_state, trace, tube = _settle(cellmap, turns, choose, say, tuned_state)
        gains = tuned_state[0]
        proved, follower = _prove(cellmap, gains, trace, tube, say, earlier)
        earlier = follower
        nothing = not planned and all(p.value is None for p in proved.values())
        if stated or proved == planned or nothing:
            break
        planned = proved
    if not _covered(turns, proved):  # did not settle: plan without the proofs (sound)
        say("the proved follower offsets did not settle; planning with Y = w/2")
        turns = plan_turns(cellmap, follower_offset, None, None)
        turns, sources, tuned_state, trace, tube = _settle(cellmap, turns, choose, say, tuned_state)
        gains = tuned_state[0]
        proved, follower = _prove(cellmap, gains, trace, tube, say, earlier)  # this plan's
    turns = _with_proofs(turns, proved)
    w_tuned, tuned = max(results.items())
    cells = _certify_cells(
        cellmap, sources, {w_tuned: tuned.certificate}, gains, (k1_max, k2_max), say
    )
    ultimate = tuned.ultimate
    eps = (
        tuned.eps_r,
        ""
        if tuned.eps_r is not None
        else (ultimate.reason if ultimate is not None else _no_ultimate(cellmap.scenario)),
    )
    assert tuned_state is not None  # set by the first of the OFFSET_ROUNDS (>= 1) rounds
    actuators = results[tuned_state[1]].actuators
    clearance = _clearance(cellmap, gains, tube, follower, say)
    plan = _assemble(
        cellmap, map_digest, gains, eps, turns, cells, trace, proved, actuators, tube, clearance
    )
    chosen = results[tuned_state[1]]
    limits = tuple((n, p) for n, p in chosen.allowed if not n.startswith("visibility") and p)
    return dataclasses.replace(plan, limit_margin=chosen.limit_margin, limits=limits)


def _no_ultimate(scenario: Scenario) -> str:
    """Why the plan has no eps_r when the tuner returned no ultimate set."""
    if not scenario.time.continuous:
        return "not certified for a sampled follower (the ultimate set is a continuous-time notion)"
    return "law without an ultimate-set template"


def _require_turnable(cellmap: CellMap) -> None:
    """Every corner must have a safe R_L for *some* follower offset (Y = 0), else no gains
    or offset proof can help: ParameterError naming the corner and its binding constraint."""
    for t in plan_turns(cellmap, None, None, {}):
        if not straight_behind(t).feasible:
            raise ParameterError(
                f"plan.sequence[{t.index + 1}]",
                f"corner '{t.from_cell}' -> '{t.to_cell}'",
                "a corner with a safe R_L for some follower offset (none even with F straight"
                f" behind L; widths {t.interval.geometry.width:g} m / "
                f"{t.interval.geometry.next_width:g} m, room before the next exit"
                f" {t.interval.geometry.next_exit:g} m)",
            )


def check_mission(
    cellmap: CellMap,
    *,
    gains: Gains,
    R_L: Mapping[int, float],
    follower_offset: float | None = None,
    map_digest: str = "",
    progress: Progress | None = None,
) -> MissionPlan:
    """Certify *given* gains and corner radii for the mission (no tuning), and replay them.

    A radius outside the sound interval makes the plan REFUTED, as does a refuted cell.
    ``R_L`` maps each corner index to its radius; ``eps_r`` is not searched here.
    """
    at = corners(cellmap)
    if sorted(R_L) != at:
        raise ParameterError("R_L", sorted(R_L), f"one radius per corner {at}")
    turns = plan_turns(cellmap, follower_offset, R_L)
    say = progress or (lambda _msg: None)
    cm = dataclasses.replace(cellmap, scenario=dataclasses.replace(cellmap.scenario, gains=gains))
    turns, sources, _, trace, tube = _settle(cm, turns, None, say)
    proved, follower = _prove(cm, gains, trace, tube, say)  # R_L is given: Y does not matter
    turns = with_replay(plan_turns(cm, follower_offset, R_L, proved), trace, cm)
    turns = _with_proofs(turns, proved)
    cells = _certify_cells(cm, sources, {}, gains, (DEFAULT_K1_MAX, DEFAULT_K2_MAX), say)
    from viscert.gains.sampled_tuning import prove_sampled_actuator_limits

    worst = _cell_scenario(cm.scenario, max(c.w_LM for c in cells), gains)
    # every command the (sampled, noisy) follower can hold; the CT proof when continuous
    actuators = prove_sampled_actuator_limits(worst, cm.u_FM, cm.w_FM, progress=say)
    eps = (None, "not searched (given gains)")
    clearance = _clearance(cm, gains, tube, follower, say)
    plan = _assemble(
        cm, map_digest, gains, eps, turns, cells, trace, proved, actuators, tube, clearance
    )
    from viscert.gains.tuning import limit_polygons

    box = (DEFAULT_K1_MAX, DEFAULT_K2_MAX)
    limits = tuple((n, p) for n, p in limit_polygons(worst, cm.u_FM, cm.w_FM, box) if p)
    return dataclasses.replace(plan, limits=limits)


def _certify_cells(
    cellmap: CellMap,
    sources: list[dict[str, float]],
    certificates: dict[float, Certificate],
    gains: Gains,
    box: tuple[float, float],
    say: Progress,
) -> list[CellPlan]:
    """Certify ``gains`` for every cell with its own bounds; one gain region per distinct w_LM.

    ``certificates`` holds those already known (the tuner's, for the worst cell).
    """
    from viscert.gains.region import gain_region
    from viscert.invariance.certify import certify

    regions: dict[float, GainRegion] = {}
    cells = []
    for j, (cell, src) in enumerate(zip(cellmap.plan_cells, sources, strict=True)):
        w = _bound(src)
        scenario = _cell_scenario(cellmap.scenario, w, gains)
        if w not in certificates:
            say(f"certifying cell '{cell.name}' (w_LM = {w:.4g} rad/s)")
            certificates[w] = certify(scenario, method="interval")
        if w not in regions and scenario.time.continuous:
            say(f"gain region of cell '{cell.name}'")
            regions[w] = gain_region(scenario, k1_max=box[0], k2_max=box[1], k2=gains.k2)
        # A sampled cell has no convex certified region (viscert.gains.sampled_region): None.
        cell_plan = CellPlan(
            j, cell.name, scenario.leader.u_LM, w, dict(src), certificates[w], regions.get(w)
        )
        cells.append(cell_plan)
    return cells


def replay_problems(
    trace: MissionTrace, cellmap: CellMap, cells: list[CellPlan], turns: list[TurnPlan]
) -> list[str]:
    """What the replay contradicts: h_k, walls, contact, sight, the bounds assumed.

    A replay that ended before the goal (its horizon, its work budget: ``trace.outcome``)
    contradicts nothing by that alone; :func:`_assemble` reports it as UNKNOWN.
    """
    problems = []
    if trace.max_h > 0.0:
        problems.append(f"max h_k = {trace.max_h:.4g} > 0 (L left the view or contact)")
    if trace.min_wall_clearance < 0.0:
        problems.append(f"wall clearance {trace.min_wall_clearance:.4g} m < 0 (collision)")
    if trace.min_separation < 2 * cellmap.r_0:
        problems.append(f"separation {trace.min_separation:.4g} m < 2 r_0 (robots touch)")
    if trace.occluded:
        problems.append("the line of sight F-L crosses a wall")
    if trace.max_leader_turn_rate > max(c.w_LM for c in cells) * (1 + REPLAY_RATE_RTOL):
        problems.append(f"leader |w_L| = {trace.max_leader_turn_rate:.4g} above every cell bound")
    for name, value, limit in (
        ("u_F", trace.max_follower_speed, cellmap.u_FM),
        ("w_F", trace.max_follower_turn_rate, cellmap.w_FM),
    ):
        if limit is not None and value > limit * (1 + LIMIT_RTOL):
            problems.append(f"follower |{name}| = {value:.4g} above the actuator limit {limit:g}")
    for c in cells:
        proved = c.w_sources.get("field_proved")
        if proved is not None and c.w_sources["field_sampled"] > proved:
            problems.append(
                f"cell '{c.name}': replay's field rate {c.w_sources['field_sampled']:.4g}"
                f" above the proved {proved:.4g}"
            )
    for t in turns:
        if t.replay_offset is None and not trace.reached_goal:
            continue  # the replay ended before this turn
        if t.proved_offset is not None and (
            t.replay_offset is None or t.replay_offset > t.proved_offset
        ):
            measured = "not reached" if t.replay_offset is None else f"{t.replay_offset:.4g} m"
            problems.append(
                f"turn {t.index}: replay |y_F(t*)| = {measured} above the proved bound"
                f" {t.proved_offset:.4g} m"
            )
    return problems


def offset_violations(turns: list[TurnPlan]) -> list[str]:
    """Turns whose replay offset |y_F(t*)| exceeds the bound Y the interval assumes.

    A proved Y is checked in :func:`replay_problems` instead (exceeding it is a bug, not a
    violated assumption).
    """
    out = []
    for t in turns:
        if t.offset_source == SOURCE_PROVED:
            continue
        Y = t.interval.geometry.offset
        if t.replay_offset is None or t.replay_offset > Y:
            measured = "not reached" if t.replay_offset is None else f"{t.replay_offset:.4g} m"
            out.append(f"turn {t.index}: replay |y_F(t*)| = {measured} > Y = {Y:.4g} m")
    return out


def _ending(trace: MissionTrace) -> str:
    return f"{trace.outcome.value}: {trace.outcome_reason}"


def _leader_note(tube: LeaderTube) -> str:
    """Where the per-cell leader rates come from, for the plan's reason."""
    if tube.failure is None:
        return "; leader rates proved (leader tube)"
    return (
        f"; leader field rates sampled x {LEADER_MARGIN:g} (stated margin: the leader"
        f" tube failed: {tube.failure})"
    )


def _assemble(
    cellmap: CellMap,
    map_digest: str,
    gains: Gains,
    eps: tuple[float | None, str],
    turns: list[TurnPlan],
    cells: list[CellPlan],
    trace: MissionTrace,
    proofs: Mapping[int, OffsetProof],
    actuators: tuple[FaceResult, ...],
    tube: LeaderTube,
    clearance: ClearanceProof,
) -> MissionPlan:
    """The plan verdict: safe turns AND certified cells AND the actuator limits proved over K
    (for the worst cell's leader box), the replay must agree, AND the whole-mission tube
    proof must hold (else UNKNOWN, naming it and what would help)."""
    bad_turns = [t for t in turns if not t.safe]
    bad_cells = [c for c in cells if c.verdict is not Verdict.CERTIFIED]
    refuted = [c for c in bad_cells if c.verdict is Verdict.REFUTED]
    bad_limits = [a for a in actuators if a.verdict is not Verdict.CERTIFIED]
    problems = replay_problems(trace, cellmap, cells, turns)
    replayed = [t for t in turns if trace.reached_goal or t.replay_offset is not None]
    violated = offset_violations(replayed)
    replay_notes = list(problems)
    if not trace.reached_goal:
        replay_notes.append(f"the replay ended before the goal ({_ending(trace)})")
    checks = mission_proofs(
        turns, cells, actuators, violated, replay_notes, tube, clearance, LEADER_MARGIN
    )
    if bad_turns:
        t, iv = bad_turns[0], bad_turns[0].interval
        where = f"turn {t.index} ({t.from_cell} -> {t.to_cell})"
        if iv.feasible:
            reason = (
                f"{where}: R_L = {t.R_L:.4g} m outside the safe interval "
                f"[{iv.R_L_min:.4g}, {iv.R_L_max:.4g}]"
            )
        elif iv.feasible_offset is not None:
            reason = (
                f"{where} infeasible for Y = {iv.geometry.offset:.4g} m ({t.offset_source}): no"
                f" safe R_L; feasible for a follower-offset bound Y <= {iv.feasible_offset:.4g} m"
                " (--follower-offset or plan.follower_offset_m)"
            )
        else:
            reason = f"{where} infeasible for every follower offset"
        verdict = Verdict.REFUTED
    elif refuted:
        verdict, reason = (
            Verdict.REFUTED,
            f"cell '{refuted[0].name}': {refuted[0].certificate.reason}",
        )
    elif bad_cells:
        verdict, reason = Verdict.UNKNOWN, f"cell '{bad_cells[0].name}' not decided"
    elif bad_limits:
        verdict = Verdict(status_of(checks, "actuators"))
        reason = f"actuator limit {bad_limits[0].name} over K: {bad_limits[0].verdict.value}"
        if bad_limits[0].touch:
            reason += f" ({bad_limits[0].touch})"
    elif violated:
        verdict, reason = Verdict.REFUTED, "assumption violated: " + "; ".join(violated)
    elif problems:
        verdict = Verdict.UNKNOWN
        reason = "BUG: the replay contradicts the certified plan: " + "; ".join(problems)
        if not trace.reached_goal:
            reason += f" (the replay ended before the goal: {_ending(trace)})"
    elif not trace.reached_goal:
        verdict = Verdict.UNKNOWN
        reason = (
            f"the mission replay ended before the goal ({_ending(trace)}): every cell and turn"
            " is certified, but the replay does not confirm the plan"
        )
    elif clearance.verdict is not Verdict.CERTIFIED:
        verdict = Verdict.UNKNOWN
        reason = (
            f"whole-mission tube proof failed: {clearance.reason}; what would help:"
            f" {tube_help(clearance)}. The other proofs hold (every cell certified, every turn"
            " inside its R_L interval -- the trailer model's, a design aid, not a proof about"
            " the closed loop)" + _leader_note(tube)
        )
    else:
        verdict, reason = Verdict.CERTIFIED, "every cell certified, every turn feasible"
        reason += _leader_note(tube)
        walls = min(clearance.leader_clearance, clearance.follower_clearance)
        reason += (
            "; wall clearance, line of sight and view proved over the whole mission by the"
            f" tubes (clearance >= {walls:.3g} m)"
        )
        proved = [t for t in turns if t.offset_source == SOURCE_PROVED]
        if proved:
            Y = max(t.interval.geometry.offset for t in proved)
            reason += (
                f"; follower offset Y <= {Y:.4g} m proved by box reachability from the start poses"
            )
        stated = [t for t in turns if t.offset_source not in (SOURCE_NONE, SOURCE_PROVED)]
        if stated:
            Y = max(t.interval.geometry.offset for t in stated)
            reason += (
                f"; certified under the stated follower-offset bound Y <= {Y:.4g} m"
                f" ({stated[0].offset_source})"
            )
    worst = max(cells, key=lambda c: c.w_LM)
    return MissionPlan(
        map_name=cellmap.name,
        map_digest=map_digest,
        scenario=_cell_scenario(cellmap.scenario, worst.w_LM, gains),
        k1=gains.k1,
        k2=gains.k2,
        margin=max(c.certificate.margin for c in cells),
        eps_r=eps[0],
        eps_r_reason=eps[1],
        turns=tuple(turns),
        cells=tuple(cells),
        verdict=verdict,
        reason=reason,
        replay=trace.summary(),
        replay_problems=tuple(problems),
        trace=trace,
        u_FM=cellmap.u_FM,
        w_FM=cellmap.w_FM,
        offset_tube=next((p.tube for p in proofs.values() if p.tube is not None), None),
        actuators=actuators,
        leader_tube=tube,
        clearance=clearance,
        proofs=checks,
    )
