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
from dataclasses import dataclass

from viscert.invariance.certificate import FaceResult, Verdict
from viscert.mission.clearance import ClearanceProof

#: Status of a proof that the plan rests on as a stated assumption, not a proof.
ASSUMED = "assumed"
#: Status of a proof the map does not ask for (no actuator limits).
NOT_REQUIRED = "not required"


@dataclass(frozen=True)
class MissionProof:
    """One proof behind the mission verdict: its name, status and what it showed."""

    name: str
    #: A :class:`Verdict` value, :data:`ASSUMED` or :data:`NOT_REQUIRED`.
    status: str
    detail: str

    def to_json(self) -> dict[str, str]:
        return {"status": self.status, "detail": self.detail}


def tube_help(clearance: ClearanceProof) -> str:
    """What would let the whole-mission tube proof succeed, from what it failed on."""
    hints = []
    walls = (clearance.leader_clearance, clearance.follower_clearance)
    if any(math.isnan(v) for v in walls):
        hints.append("tubes that cover the whole mission (a finer follower tube)")
    if any(v < 0.0 for v in walls):
        hints.append(
            "another R_L inside the safe interval, e.g. a smaller one (check-mission --R-L),"
            " so that the robots keep clear of the walls at the corners"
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
        detail = f"every limit proved over K (largest proved max of +-input - limit {worst:.4g})"
        return MissionProof("actuators", Verdict.CERTIFIED.value, detail)
    status = Verdict.REFUTED if any(a.verdict is Verdict.REFUTED for a in bad) else Verdict.UNKNOWN
    detail = "; ".join(f"{a.name}: {a.verdict.value} ({a.touch or a.note})" for a in bad)
    return MissionProof("actuators", status.value, detail)


def status_of(proofs: Sequence[MissionProof], name: str) -> str:
    return next(p.status for p in proofs if p.name == name)
