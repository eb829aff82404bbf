"""Corner radii safe for every robot of a convoy L -> F1 -> ... -> F_N (issue 14).

A trailer at distance r_d behind a robot on a circle of radius R turns, in the steady state of
the trailer model of :mod:`viscert.models.turning`, on the concentric circle of radius
sqrt(R^2 - r_d^2). Down a chain of trailers the radii nest: F_i turns on radius
sqrt(R_L^2 - i r_d^2), the circle of *one* trailer of length sqrt(i) r_d behind L -- a
follower of a follower turns tighter again. Link i's corner geometry is therefore that of
:func:`viscert.models.turning.turn_interval` with r_d -> sqrt(i) r_d, and, conservatively,
the lateral offset bound Y -> min(i Y, w/2): the offsets of the links, each bounded by Y,
add up along the chain. Every other field of the geometry (walls, L's lane, the hand-over,
the next exit) is the corner's.

Like link 1's interval, this is the trailer model's answer: a design aid for choosing R_L,
not a proof about the closed loop (the chain's arc is exactly nested; its tractrix after E is
the equivalent trailer's, not the chain's). R_L is chosen in the intersection of every
link's interval; the convoy's verdict rests on the per-link certificates and the replay.
"""

from __future__ import annotations

import dataclasses
import functools
import math

from viscert.models.turning import TurnGeometry, TurnInterval, turn_interval


def link_geometry(geom: TurnGeometry, link: int) -> TurnGeometry:
    """The corner geometry of link ``link`` (1: ``geom`` itself; see the module docstring)."""
    if link == 1:
        return geom
    offset = None if geom.follower_offset is None else min(link * geom.offset, geom.width / 2)
    return dataclasses.replace(geom, rd=math.sqrt(link) * geom.rd, follower_offset=offset)


@functools.cache
def link_interval(geom: TurnGeometry, link: int) -> TurnInterval:
    """The sound trailer-model interval of R_L for follower ``link`` at this corner."""
    return turn_interval(link_geometry(geom, link))


def common_interval(geom: TurnGeometry, followers: int) -> tuple[float, float] | None:
    """[lo, hi]: the R_L safe for every follower 1..``followers`` (None: none is)."""
    lo, hi = 0.0, math.inf
    for link in range(1, followers + 1):
        iv = link_interval(geom, link)
        if not iv.feasible or iv.R_L_min is None or iv.R_L_max is None:
            return None
        lo, hi = max(lo, iv.R_L_min), min(hi, iv.R_L_max)
    return (lo, hi) if lo <= hi else None


def convoy_radius(interval: TurnInterval, followers: int) -> float | None:
    """The R_L chosen for a corner: the middle of the common interval of every follower.

    One follower: the middle of ``interval`` (today's choice, unchanged); no common interval:
    that same link-1 choice (the convoy's turn proof then names the link that fails).
    """
    if not interval.feasible or interval.R_L_min is None or interval.R_L_max is None:
        return None
    if followers > 1:
        common = common_interval(interval.geometry, followers)
        if common is not None:
            return 0.5 * (common[0] + common[1])
    return 0.5 * (interval.R_L_min + interval.R_L_max)
