"""The value types of a convoy mission (issue 14) and their JSON form (``convoy`` key).

Link i is follower F_i behind robot i-1 (link 1: F1 behind the leader, today's mission, whose
fields stay at the top level of ``certified_params.json``). The ``convoy`` key holds every link
(per cell: the leader bounds it was certified for, its verdict and margin, the bounds it hands
down), every corner (each link's trailer-model interval of R_L), the replay of the whole
convoy and the convoy's proofs. :mod:`viscert.mission.convoy` computes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from viscert.convoy.bounds import HandedDown
from viscert.invariance.certificate import Certificate, Verdict
from viscert.models.parameters import Gains, LeaderBounds
from viscert.models.turning import TurnInterval

if TYPE_CHECKING:  # the tube proof's module is heavy; only its value type is named here
    from viscert.mission.convoy_tubes import ConvoyTubes

FloatArray = NDArray[np.float64]


def _finite(value: float | None) -> float | None:
    return None if value is None or not np.isfinite(value) else float(value)


@dataclass(frozen=True)
class LinkCell:
    """Link ``link`` in the cell of the sequence ``cell``: its leader box and certificate."""

    cell: int
    name: str
    leader: LeaderBounds | None  # None: the link before was not certified here
    certificate: Certificate | None
    handed_down: HandedDown | None
    reason: str

    @property
    def verdict(self) -> Verdict:
        return Verdict.UNKNOWN if self.certificate is None else self.certificate.verdict

    def face(self) -> str | None:
        """The counterexample's face, else the first face not certified (None: all are)."""
        cert = self.certificate
        if cert is None:
            return None
        if cert.counterexample is not None:
            return cert.counterexample.face
        return next((f.name for f in cert.faces if f.verdict is not Verdict.CERTIFIED), None)

    def to_json(self) -> dict[str, Any]:
        cert, leader = self.certificate, self.leader
        return {
            "cell": self.cell,
            "name": self.name,
            "leader_bounds": None
            if leader is None
            else {"u_LM": leader.u_LM, "w_LM": leader.w_LM, "forward_only": leader.forward_only},
            "verdict": self.verdict.value,
            "margin": None if cert is None else _finite(cert.margin),
            "face": self.face(),
            "certificate_digest": None if cert is None else cert.digest(),
            "handed_down": None if self.handed_down is None else self.handed_down.to_json(),
            "reason": self.reason,
        }


@dataclass(frozen=True)
class ConvoyLink:
    """Follower ``index`` (1..N) behind robot ``index - 1``, certified in every cell."""

    index: int
    gains: Gains | None
    gains_source: str
    cells: tuple[LinkCell, ...]

    @property
    def certified(self) -> bool:
        return all(c.verdict is Verdict.CERTIFIED for c in self.cells)

    def to_json(self) -> dict[str, Any]:
        gains = self.gains
        return {
            "index": self.index,
            "leader": self.index - 1,
            "follower": self.index,
            "gains": {
                "k1": None if gains is None else gains.k1,
                "k2": None if gains is None else gains.k2,
                "source": self.gains_source,
            },
            "verdict": (Verdict.CERTIFIED if self.certified else Verdict.UNKNOWN).value
            if all(c.verdict is not Verdict.REFUTED for c in self.cells)
            else Verdict.REFUTED.value,
            "cells": [c.to_json() for c in self.cells],
        }


@dataclass(frozen=True)
class ConvoyTurn:
    """Corner ``index``: each follower's trailer-model interval and the common R_L."""

    index: int
    R_L: float | None
    intervals: tuple[TurnInterval, ...]  # follower 1, 2, ...

    def failing_link(self) -> int | None:
        """The first follower whose interval is empty or does not hold R_L (None: all do)."""
        for link, iv in enumerate(self.intervals, start=1):
            lo, hi = iv.R_L_min, iv.R_L_max
            if self.R_L is None or lo is None or hi is None or not lo <= self.R_L <= hi:
                return link
        return None

    def to_json(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "R_L": _finite(self.R_L),
            "safe_for_every_robot": self.failing_link() is None,
            "links": [
                {
                    "link": link,
                    "rd_equivalent": iv.geometry.rd,
                    "follower_offset": iv.geometry.offset,
                    "feasible": iv.feasible,
                    "R_L_min": _finite(iv.R_L_min),
                    "R_L_max": _finite(iv.R_L_max),
                    "feasible_offset": _finite(iv.feasible_offset),
                }
                for link, iv in enumerate(self.intervals, start=1)
            ],
        }


@dataclass(frozen=True)
class ConvoyReplay:
    """The replay of the whole convoy: poses of every robot and what it checked.

    ``poses[i]`` are robot i's (x, y, theta) rows (0: the leader, 1: F1 from the mission
    replay, 2..: the followers integrated behind their predecessors).
    """

    t: FloatArray = field(repr=False)
    poses: tuple[FloatArray, ...] = field(repr=False)
    #: Per link i = 1..N: max h_k, whether the sight line crossed a wall.
    max_h: tuple[float, ...]
    occluded: tuple[bool, ...]
    #: Per robot 0..N: the smallest wall clearance [m] (inflated walls).
    wall_clearance: tuple[float, ...]
    #: Per pair (i, j), i < j: the smallest distance of their centres [m].
    separation: tuple[tuple[int, int, float], ...]
    #: Per follower 2..N: max |u_F|, max |w_F|.
    max_inputs: tuple[tuple[float, float], ...]
    problems: tuple[str, ...]
    note: str

    def to_json(self) -> dict[str, Any]:
        return {
            "max_h": [_finite(v) for v in self.max_h],
            "occluded": list(self.occluded),
            "min_wall_clearance": [_finite(v) for v in self.wall_clearance],
            "min_separation": [
                {"robots": [i, j], "distance": _finite(d)} for i, j, d in self.separation
            ],
            "max_follower_inputs": [
                {"follower": k + 2, "u_F": _finite(u), "w_F": _finite(w)}
                for k, (u, w) in enumerate(self.max_inputs)
            ],
            "problems": list(self.problems),
            "note": self.note,
        }


@dataclass(frozen=True)
class ConvoyPlan:
    """Every link, corner and check of a convoy mission, and the convoy's verdict."""

    followers: int
    links: tuple[ConvoyLink, ...]
    turns: tuple[ConvoyTurn, ...]
    replay: ConvoyReplay | None
    #: (name, status, detail) of each proof behind ``verdict``.
    proofs: tuple[tuple[str, str, str], ...]
    verdict: Verdict
    reason: str
    #: The tube proof of followers 2..N (None: not attempted).
    tubes: ConvoyTubes | None = field(default=None, compare=False)

    def to_json(self) -> dict[str, Any]:
        return {
            "followers": self.followers,
            "robots": self.followers + 1,
            "verdict": self.verdict.value,
            "reason": self.reason,
            "links": [link.to_json() for link in self.links],
            "turns": [t.to_json() for t in self.turns],
            "replay": None if self.replay is None else self.replay.to_json(),
            "proofs": {n: {"status": s, "detail": d} for n, s, d in self.proofs},
            "tubes": None if self.tubes is None else self.tubes.to_json(),
        }
