"""The mission verdict: CERTIFIED only when every proof about the actual closed loop holds.

The proofs, in the order in which a failure decides the verdict:

1. ``turns``: every R_L inside the sound interval of (18)-(19) (refuted if not). That
   interval is for the paper's trailer model: a design aid, not a proof about the loop.
2. ``cells``: every cell's certificate of (13) for the chosen gains (refuted / unknown).
3. ``actuators``: |u_F| <= u_FM, |w_F| <= w_FM over K for the worst cell (refuted /
   unknown; "not required" when the map has no limits).
4. ``follower_offsets``: a *stated* offset bound Y is not exceeded in the replay (refuted:
   the assumption is violated); a proved Y must not be exceeded either (see 5).
5. ``replay``: the replay agrees with the proofs (a contradiction is a bug: unknown).
6. ``tubes``: walls, line of sight, separation and view over the whole mission from the
   leader's and follower's box tubes (:class:`viscert.mission.clearance.ClearanceProof`).
   Only this proof is about the actual closed loop along the whole mission: if the tubes
   cannot prove it, the plan is UNKNOWN, with the failed check and what would help.

``leader_rates`` is listed too: proved by the leader tube, or "assumed" (the sampled rate
times a stated margin, which the reason states).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from viscert.invariance.certificate import FaceResult, Verdict
from viscert.mission.clearance import ClearanceProof
from viscert.mission.leader_tube import LeaderTube
from viscert.mission.plan import ASSUMED, NOT_REQUIRED, CellPlan, MissionProof, TurnPlan
from viscert.mission.turns import SOURCE_NONE, SOURCE_PROVED


def tube_help(clearance: ClearanceProof) -> str:
    """What would let the whole-mission tube proof succeed, from what it failed on."""
    hints = []
    walls = (clearance.leader_clearance, clearance.follower_clearance)
    if any(math.isnan(v) for v in walls):
        hints.append("tubes that cover the whole mission (a finer follower tube)")
    if any(v < 0.0 for v in walls):
        hints.append(
            "another R_L inside the safe interval at the corners (check-mission --R-L; the"
            " tubes' clearance depends on it, not always in the same direction)"
        )
    if clearance.sight_clearance <= 0.0 or clearance.h_max > 0.0 or any(v < 0.0 for v in walls):
        hints.append("a finer tube (smaller boxes are less conservative)")
    if clearance.h_max > 0.0:
        hints.append("gains with a larger margin")
    return "; ".join(hints) or "a finer tube"


def tube_proof(clearance: ClearanceProof | None) -> MissionProof:
    if clearance is None:
        return MissionProof("tubes", Verdict.UNKNOWN.value, "not computed")
    return MissionProof("tubes", clearance.verdict.value, clearance.reason)


def limits_proof(actuators: Sequence[FaceResult]) -> MissionProof:
    if not actuators:
        return MissionProof("actuators", NOT_REQUIRED, "no actuator limits in the map")
    bad = [a for a in actuators if a.verdict is not Verdict.CERTIFIED]
    if not bad:
        worst = max(a.margin for a in actuators)
        where = "K + noise" if any("(measured)" in a.name for a in actuators) else "K"
        detail = (
            f"every limit proved over {where} (largest proved max of +-input - limit {worst:.4g})"
        )
        return MissionProof("actuators", Verdict.CERTIFIED.value, detail)
    status = Verdict.REFUTED if any(a.verdict is Verdict.REFUTED for a in bad) else Verdict.UNKNOWN
    detail = "; ".join(f"{a.name}: {a.verdict.value} ({a.touch or a.note})" for a in bad)
    return MissionProof("actuators", status.value, detail)


def status_of(proofs: Sequence[MissionProof], name: str) -> str:
    return next(p.status for p in proofs if p.name == name)


def mission_proofs(
    turns: Sequence[TurnPlan],
    cells: Sequence[CellPlan],
    actuators: Sequence[FaceResult],
    violated: Sequence[str],
    problems: Sequence[str],
    tube: LeaderTube,
    clearance: ClearanceProof,
    leader_margin: float,
) -> tuple[MissionProof, ...]:
    """Every proof behind the plan verdict with its status (module docstring).

    ``leader_margin``: the stated factor on the sampled leader rates used when the leader
    tube failed (:data:`viscert.mission.tune.LEADER_MARGIN`).
    """
    bad = [t for t in turns if not t.safe]
    turn_detail = (
        f"{len(turns)} turn(s), every R_L inside its safe interval (trailer model)"
        if not bad
        else f"turn {bad[0].index}: R_L outside its safe interval or no safe R_L"
    )
    undecided = [c for c in cells if c.verdict is not Verdict.CERTIFIED]
    cell_status = (
        Verdict.CERTIFIED
        if not undecided
        else Verdict.REFUTED
        if any(c.verdict is Verdict.REFUTED for c in undecided)
        else Verdict.UNKNOWN
    )
    cell_detail = (
        f"{len(cells)} cell(s) certified (interval method)"
        if not undecided
        else "; ".join(f"cell '{c.name}': {c.verdict.value}" for c in undecided)
    )
    stated = [t for t in turns if t.offset_source not in (SOURCE_NONE, SOURCE_PROVED)]
    if violated:
        offsets = MissionProof("follower_offsets", Verdict.REFUTED.value, "; ".join(violated))
    elif stated:
        offsets = MissionProof(
            "follower_offsets", ASSUMED, f"stated bound ({stated[0].offset_source}), kept in replay"
        )
    elif not turns:
        offsets = MissionProof("follower_offsets", NOT_REQUIRED, "no corner")
    else:
        offsets = MissionProof(
            "follower_offsets", Verdict.CERTIFIED.value, "proved (reachability) or Y = w/2"
        )
    leader = (
        MissionProof("leader_rates", Verdict.CERTIFIED.value, "proved by the leader tube")
        if tube.failure is None
        else MissionProof(
            "leader_rates", ASSUMED, f"sampled x {leader_margin:g}: leader tube {tube.failure}"
        )
    )
    replay = (
        MissionProof("replay", Verdict.CERTIFIED.value, "the replay agrees with the proofs")
        if not problems
        else MissionProof("replay", Verdict.UNKNOWN.value, "; ".join(problems))
    )
    return (
        MissionProof("turns", (Verdict.REFUTED if bad else Verdict.CERTIFIED).value, turn_detail),
        MissionProof("cells", cell_status.value, cell_detail),
        limits_proof(actuators),
        offsets,
        leader,
        replay,
        tube_proof(clearance),
    )
