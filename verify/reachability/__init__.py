"""Reachability: the invariance kernel of K (inner proved, outer witnessed) and the worst leader.

May import viscert.models, viscert.arithmetic and viscert.invariance; never report or cli.
"""

from viscert.reachability.family import Member, MemberResult, certify_member, full_member
from viscert.reachability.kernel import (
    InnerEstimate,
    OuterEstimate,
    Witness,
    inner_estimate,
    outer_estimate,
    reach_verdict,
)
from viscert.reachability.replay import LeaderSignal, Replay, replay

__all__ = [
    "InnerEstimate",
    "LeaderSignal",
    "Member",
    "MemberResult",
    "OuterEstimate",
    "Replay",
    "Witness",
    "certify_member",
    "full_member",
    "inner_estimate",
    "outer_estimate",
    "reach_verdict",
    "replay",
]
