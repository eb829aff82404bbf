"""The plan of ``viscert tune --map`` and its files: ``certified_params.json`` and ROS 2 YAML.

The value types (:class:`TurnPlan`, :class:`CellPlan`, :class:`MissionPlan`) live here with
their JSON form; :mod:`viscert.mission.tune` computes them.

Both are deterministic for the same map and options: sorted keys, no timestamps, no paths,
floats written by ``repr`` (shortest round-trip form). The YAML is written by hand (no
dependency) in the ROS 2 layout ``<node>: {ros__parameters: {...}}`` with flat values only:
scalars and homogeneous arrays; ``None`` values and empty arrays are left out (a ROS 2
parameter needs a type).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from viscert.gains.region import GainRegion
from viscert.invariance.certificate import Certificate, FaceResult, Verdict
from viscert.mission.clearance import ClearanceProof
from viscert.mission.convoy_plan import ConvoyPlan
from viscert.mission.follower_tube import Reach
from viscert.mission.leader_tube import LeaderTube
from viscert.mission.simulation import MissionTrace
from viscert.models.parameters import Scenario
from viscert.models.turning import TurnInterval

#: Version of the JSON layout (bump when a key changes meaning), written as
#: ``schema_version`` (the key of every viscert JSON) and as the older ``format_version``.
SCHEMA_VERSION = 1
FORMAT_VERSION = SCHEMA_VERSION


@dataclass(frozen=True)
class TurnPlan:
    """Corner k, between the k-th and (k+1)-th cells of the sequence."""

    index: int
    from_cell: str
    to_cell: str
    interval: TurnInterval
    #: Where Y comes from: "assumed (--follower-offset)", "assumed (map)", "proved
    #: (reachability)" or "anywhere in the cell (w/2)" (see :mod:`viscert.mission.turns`).
    offset_source: str
    R_L: float | None
    #: |y_F| (measured, never used as a bound) and the leader's lateral offset from the face
    #: midpoint at t* in the replay.
    replay_offset: float | None = None
    replay_leader_offset: float | None = None
    #: The bound of |y_F(t*)| the mission certifier proved (None: none) and how, or why not.
    proved_offset: float | None = None
    proved_offset_reason: str = ""

    @property
    def feasible(self) -> bool:
        return self.interval.feasible

    @property
    def safe(self) -> bool:
        """R_L inside the sound interval (so the transition is feasible)."""
        iv = self.interval
        return bool(
            iv.feasible
            and self.R_L is not None
            and iv.R_L_min is not None
            and iv.R_L_max is not None
            and iv.R_L_min <= self.R_L <= iv.R_L_max
        )

    @property
    def side(self) -> str:
        return "left" if self.interval.geometry.left else "right"


@dataclass(frozen=True)
class CellPlan:
    """The leader bounds of one cell of the sequence and the chosen gains' certificate."""

    index: int
    name: str
    u_LM: float
    w_LM: float
    #: Where w_LM comes from: sampled (17) rate x LEADER_MARGIN, corner arcs, point turn.
    w_sources: Mapping[str, float]
    certificate: Certificate
    region: GainRegion | None

    @property
    def verdict(self) -> Verdict:
        return self.certificate.verdict


#: Status of a proof that the plan rests on as a stated assumption, not a proof.
ASSUMED = "assumed"
#: Status of a proof the map does not ask for (no actuator limits, no corner).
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


@dataclass(frozen=True)
class MissionPlan:
    """Everything ``viscert tune --map`` reports; see :func:`plan_json` for the file form."""

    map_name: str
    map_digest: str
    scenario: Scenario  # the map's scenario with the chosen gains (w_LM: the worst cell's)
    k1: float
    k2: float
    #: The weakest cell's margin: the largest proved bound of max hdot (< 0 is safe).
    margin: float
    eps_r: float | None
    eps_r_reason: str
    turns: tuple[TurnPlan, ...]
    cells: tuple[CellPlan, ...]
    verdict: Verdict
    reason: str
    replay: Mapping[str, float | bool | str]
    replay_problems: tuple[str, ...]
    trace: MissionTrace = field(repr=False, compare=False)
    #: The map's actuator limits of F (tuned for, and checked over the replay).
    u_FM: float | None = None
    w_FM: float | None = None
    #: Proofs of the actuator limits over K for the worst cell (empty: no limits in the map).
    actuators: tuple[FaceResult, ...] = ()
    #: The proved tube of the leader's plan behind the per-cell w_LM and the offset proofs.
    leader_tube: LeaderTube | None = field(default=None, repr=False, compare=False)
    #: Walls, sight and view checked over the whole mission on the two tubes.
    clearance: ClearanceProof | None = None
    #: The box tube behind the proved follower offsets (None: none was computed).
    offset_tube: Reach | None = field(default=None, repr=False, compare=False)
    #: Every proof behind ``verdict`` with its status (:mod:`viscert.mission.verdict`).
    proofs: tuple[MissionProof, ...] = ()
    #: The relative margin the tuned gains keep from the actuator and ultimate-set limits
    #: (None: the gains were given, not tuned).
    limit_margin: float | None = None
    #: (name, allowed gain polygon) of each such limit for the worst cell (for the figure).
    limits: tuple[tuple[str, tuple[tuple[float, float], ...]], ...] = field(
        default=(), repr=False, compare=False
    )
    #: The convoy behind F1 (``[convoy] followers > 1``; None: today's two-robot mission).
    convoy: ConvoyPlan | None = field(default=None, compare=False)

    @property
    def R_L(self) -> dict[int, float]:
        return {t.index: t.R_L for t in self.turns if t.R_L is not None}


def finite_or_none(value: float | None) -> float | None:
    """JSON-safe float: None for None, inf and nan."""
    return None if value is None or not math.isfinite(value) else float(value)


def turn_json(turn: TurnPlan) -> dict[str, Any]:
    """One corner: the interval (sound), the paper's (18)/(19) beside it, the chosen R_L."""
    iv, geom = turn.interval, turn.interval.geometry
    return {
        "index": turn.index,
        "from_cell": turn.from_cell,
        "to_cell": turn.to_cell,
        "side": turn.side,
        "width": geom.width,
        "next_width": geom.next_width,
        "follower_offset": geom.offset,
        "follower_offset_source": str(turn.offset_source),
        "follower_offset_measured": finite_or_none(turn.replay_offset),
        "follower_offset_proved": finite_or_none(turn.proved_offset),
        "follower_offset_proof": turn.proved_offset_reason,
        "handover": geom.handover,
        "feasible": iv.feasible,
        "feasible_offset": finite_or_none(iv.feasible_offset),
        "R_Fw": finite_or_none(iv.R_Fw),
        "R_L_min": finite_or_none(iv.R_L_min),
        "R_L_max": finite_or_none(iv.R_L_max),
        "R_L": finite_or_none(turn.R_L),
        "min_bound_by": iv.min_bound_by,
        "max_bound_by": iv.max_bound_by,
        "R_Fw_paper": finite_or_none(iv.R_Fw_paper),
        "R_L_min_paper": finite_or_none(iv.R_L_min_paper),
        "R_L_max_paper": finite_or_none(iv.R_L_max_paper),
        "replay_leader_offset": finite_or_none(turn.replay_leader_offset),
        "verdict": "feasible" if iv.feasible else "infeasible",
    }


def cell_json(cell: CellPlan, k1: float, k2: float) -> dict[str, Any]:
    """One cell: the leader bounds used, the certificate of (k1, k2), the region summary."""
    cert, region = cell.certificate, cell.region
    out: dict[str, Any] = {
        "index": cell.index,
        "name": cell.name,
        "u_LM": cell.u_LM,
        "w_LM": cell.w_LM,
        "w_LM_sources": {k: float(v) for k, v in cell.w_sources.items()},
        "k1": k1,
        "k2": k2,
        "verdict": cell.verdict.value,
        "margin": finite_or_none(cert.margin),
        "method": cert.method,
        "arithmetic": cert.arithmetic,
        "certificate_digest": cert.digest(),
        "reason": cert.reason,
    }
    if region is not None:
        out["gain_region"] = {
            "k2_min": finite_or_none(region.k2_min),
            "k2_min_lower": finite_or_none(region.k2_min_lower),
            "k1_min": finite_or_none(region.k1_min),
            "k1_min_lower": finite_or_none(region.k1_min_lower),
            "k2_query": finite_or_none(region.k2_query),
            "vertices": [list(v) for v in region.vertices],
            "box": list(region.box),
            "empty_reason": region.empty_reason,
        }
    return out


def plan_json(plan: MissionPlan) -> dict[str, Any]:
    """The whole plan as a JSON-ready dict (the content of ``certified_params.json``)."""
    from viscert.invariance.certificate import package_version

    sc = plan.scenario
    out = {
        "schema_version": SCHEMA_VERSION,
        "format_version": FORMAT_VERSION,
        "version": package_version(),
        "map": {"name": plan.map_name, "digest": plan.map_digest},
        "verdict": plan.verdict.value,
        "reason": plan.reason,
        # Each proof's status: the verdict is "certified" only if none is refuted/unknown.
        "proofs": {p.name: p.to_json() for p in plan.proofs},
        "law": sc.law.kind.value,
        "gamma": sc.law.gamma,
        "k1": plan.k1,
        "k2": plan.k2,
        "margin": finite_or_none(plan.margin),
        "eps_r": finite_or_none(plan.eps_r),
        "eps_r_reason": plan.eps_r_reason,
        "r_0": sc.formation.r_0,
        "r_d": sc.formation.r_d,
        "alpha": sc.sensor.alpha,
        "L_s": sc.sensor.L_s,
        # the convex camera footprint in place of (alpha, L_s)'s triangle; None: the triangle
        "footprint": None if sc.footprint is None else sc.footprint.to_json(),
        "u_LM": sc.leader.u_LM,
        "w_LM": sc.leader.w_LM,
        "forward_only": sc.leader.forward_only,
        # the follower's sampling, latency and noise the plan is certified for (issue 11)
        "time_model": sc.time.to_json(),
        "u_FM": plan.u_FM,
        "w_FM": plan.w_FM,
        "limit_margin": plan.limit_margin,
        "R_L": {str(k): v for k, v in plan.R_L.items()},
        "turns": [turn_json(t) for t in plan.turns],
        "cells": [cell_json(c, plan.k1, plan.k2) for c in plan.cells],
        "replay": {
            k: (finite_or_none(v) if isinstance(v, float) else v) for k, v in plan.replay.items()
        },
        "replay_problems": list(plan.replay_problems),
        # margin: the proved upper bound of max(+-u_F - u_FM) (or w_F) over K; < 0: the limit holds.
        "clearance_proof": None if plan.clearance is None else plan.clearance.to_json(),
        "actuators": [
            {"name": a.name, "verdict": a.verdict.value, "margin": finite_or_none(a.margin)}
            for a in plan.actuators
        ],
    }
    if plan.convoy is not None:  # only for a convoy: a two-robot plan's JSON is unchanged
        out["convoy"] = plan.convoy.to_json()
    return out
