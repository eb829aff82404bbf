"""Convoys of N robots: the compositional chain certificate (issue 14).

Public surface: :func:`certify_chain` -> :class:`Chain` of :class:`Link`, the follower input
bounds each link hands down (:func:`hand_down` -> :class:`HandedDown`), and :func:`chain_json`.
"""

from viscert.convoy.bounds import HandedDown, InputBound, hand_down
from viscert.convoy.chain import MAX_ROBOTS, MIN_ROBOTS, Chain, GainsSource, Link, certify_chain
from viscert.convoy.chain_json import chain_json

__all__ = [
    "MAX_ROBOTS",
    "MIN_ROBOTS",
    "Chain",
    "GainsSource",
    "HandedDown",
    "InputBound",
    "Link",
    "certify_chain",
    "chain_json",
    "hand_down",
]
