"""The corner turns of a mission plan: the offset bound Y, the turn geometry, R_L per corner.

Y, the bound on the follower's lateral offset |y_F| in L's frame when L starts a turn, is
taken (in this order) from ``--follower-offset``, from the map's ``plan.follower_offset_m``,
from what the mission certifier *proved* (:func:`follower_tube`: box reachability of the
closed loop from the start poses, :mod:`viscert.mission.follower_tube`; :func:`prove_offsets` reads
Y off it), else Y = w/2 (F anywhere in the cell). A stated Y is an *assumption*: the plan
is certified under it only, and the deterministic replay must not exceed it
(:func:`viscert.mission.tune.offset_violations`). The proved Y is computed and reported in
every case. The replay's offset is measured, never used as a bound.

The turn model of :mod:`viscert.models.turning` is built for the geometry the leader flies: L starts
its arc ``EXIT_CAPTURE`` before the physical exit face (:mod:`viscert.models.leader_plan`), which is
r_0 before the model's face x = 0 (the near wall of the inflated next cell), so the hand-over
distance is d = r_0 + EXIT_CAPTURE.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from viscert.mission.convoy_turns import convoy_radius
from viscert.mission.follower_tube import (
    SCHEDULE_WINDOW,
    Reach,
    TubeRun,
    leader_schedule,
    reach_run,
)
from viscert.mission.leader_tube import LeaderTube
from viscert.mission.plan import TurnPlan
from viscert.mission.sampled_tube import sampled_reach
from viscert.mission.simulation import MissionTrace
from viscert.models.cellmap import CellMap
from viscert.models.codegen import FloatArray
from viscert.models.errors import ParameterError
from viscert.models.leader_plan import EXIT_CAPTURE, is_corner
from viscert.models.numeric import cartesian_to_polar, leader_frame, scenario_vector
from viscert.models.parameters import Scenario
from viscert.models.turning import TurnGeometry, TurnInterval, turn_interval


class OffsetSource(enum.StrEnum):
    """Where Y comes from (the ``follower_offset_source`` of the JSON, byte-identical)."""

    CLI = "assumed (--follower-offset)"
    MAP = "assumed (map)"
    PROVED = "proved (reachability)"
    NONE = "anywhere in the cell (w/2)"


#: The members under their earlier module-level names.
SOURCE_CLI = OffsetSource.CLI
SOURCE_MAP = OffsetSource.MAP
SOURCE_PROVED = OffsetSource.PROVED
SOURCE_NONE = OffsetSource.NONE
#: Slack [m] when locating the exit event in the samples.
EVENT_TOL = 1e-9
#: Half width of the start box of the reach around the start poses' polar state: far above
#: the rounding of (2) and of the polar conversion.
START_PAD = 1e-9


@dataclass(frozen=True)
class ExitEvent:
    """L crossing its hand-over line before corner k's exit face, located in the samples.

    The event lies in [t_before, t_after] (consecutive samples); the offsets are those of
    the sample at t_after: |y_F| in L's frame, and L's lateral offset from the face midpoint.
    """

    index: int
    t_before: float
    t_after: float
    follower_offset: float
    leader_offset: float


@dataclass(frozen=True)
class OffsetProof:
    """A proved bound of |y_F(t*)| at one corner (``value``, None if none) and how or why not."""

    value: float | None
    reason: str
    #: The tube the bound was read from (not part of the proof's identity).
    tube: Reach | None = dataclasses.field(default=None, repr=False, compare=False)


def stated_offset(
    cellmap: CellMap, follower_offset: float | None
) -> tuple[float | None, OffsetSource]:
    """(Y, source): the CLI's value, else the map's, else None (w/2, no assumption)."""
    if follower_offset is not None:
        if not (math.isfinite(follower_offset) and follower_offset >= 0.0):
            raise ParameterError("follower_offset", follower_offset, "a finite number >= 0 [m]")
        return float(follower_offset), SOURCE_CLI
    if cellmap.follower_offset is not None:
        return cellmap.follower_offset, SOURCE_MAP
    return None, SOURCE_NONE


def handover_distance(cellmap: CellMap) -> float:
    """d [m]: how far before the model's exit face x = 0 L starts its arc (module docstring)."""
    return cellmap.r_0 + EXIT_CAPTURE


def corners(cellmap: CellMap) -> list[int]:
    """Indices k of the sequence whose exit needs a turn into cell k+1."""
    n = len(cellmap.sequence)
    return [k for k in range(n - 1) if is_corner(cellmap.exit_face(k), cellmap.exit_face(k + 1))]


def corner_geometry(cellmap: CellMap, k: int, offset: float | None) -> TurnGeometry:
    """TurnGeometry of corner k: free widths (minus 2 r_0) of the exit face and of cell k+1.

    The model is the L-corner of Fig. 5: cell k is a corridor as wide as its exit face, cell
    k+1 extends ``next_width`` beyond that face along its normal.
    """
    face, nxt = cellmap.exit_face(k), cellmap.plan_cells[k + 1]
    n, n_next = face.normal, cellmap.exit_face(k + 1).normal
    r0 = cellmap.r_0
    along = [(x - face.start[0]) * n[0] + (y - face.start[1]) * n[1] for x, y in nxt.corners]
    width, next_width = face.width - 2 * r0, max(along) - 2 * r0
    left = n[0] * n_next[1] - n[1] * n_next[0] > 0.0
    if offset is not None:
        offset = min(offset, width / 2)  # F cannot be further out than the free width
    # E must come before the line where L hands over again: cell k+1's exit (or, in the
    # last cell, the goal circle), measured from L's line of travel along n_next.
    last = k + 1 == len(cellmap.sequence) - 1
    ahead_of = cellmap.exit_face(k + 1).midpoint
    stop = cellmap.goal_stop if last else EXIT_CAPTURE
    lateral = n_next[0] * (ahead_of[0] - face.midpoint[0]) + n_next[1] * (
        ahead_of[1] - face.midpoint[1]
    )
    return TurnGeometry(
        r0,
        cellmap.scenario.formation.r_d,
        width,
        next_width,
        follower_offset=offset,
        left=left,
        handover=handover_distance(cellmap),
        next_exit=max(lateral - stop, math.ulp(1.0)),
    )


@functools.lru_cache(maxsize=256)
def _interval(geometry: TurnGeometry) -> TurnInterval:
    """:func:`viscert.models.turning.turn_interval`, once per geometry (a pure function of
    the frozen geometry; the tuner plans the same corner several times, ~0.2 s each)."""
    return turn_interval(geometry)


def midpoint(interval: TurnInterval) -> float | None:
    """The middle of the safe interval, None when the turn is infeasible."""
    if not interval.feasible or interval.R_L_min is None or interval.R_L_max is None:
        return None
    return 0.5 * (interval.R_L_min + interval.R_L_max)


def straight_behind(turn: TurnPlan) -> TurnInterval:
    """The corner's interval for Y = 0 (F straight behind L): the widest one it can have."""
    return _interval(dataclasses.replace(turn.interval.geometry, follower_offset=0.0))


def replay_radius(cellmap: CellMap, turn: TurnPlan) -> float:
    """The turn's R_L, or for an infeasible corner one to replay it with (never called safe)."""
    if turn.R_L is not None:
        return turn.R_L
    return midpoint(straight_behind(turn)) or 2.0 * cellmap.scenario.formation.r_d


def plan_turns(
    cellmap: CellMap,
    follower_offset: float | None,
    given: Mapping[int, float] | None = None,
    proved: Mapping[int, OffsetProof] | None = None,
) -> list[TurnPlan]:
    """Each corner's interval for its Y (module docstring) and its R_L (``given``, else the
    midpoint of the interval; for a convoy, of the interval every follower shares,
    :func:`viscert.mission.convoy_turns.convoy_radius`)."""
    stated, stated_source = stated_offset(cellmap, follower_offset)
    proved = proved or {}
    turns = []
    for k in corners(cellmap):
        proof = proved.get(k, OffsetProof(None, "not attempted"))
        if stated is not None:
            offset, source = stated, stated_source
        elif proof.value is not None:
            offset, source = proof.value, SOURCE_PROVED
        else:
            offset, source = None, SOURCE_NONE
        interval = _interval(corner_geometry(cellmap, k, offset))
        R_L = convoy_radius(interval, cellmap.followers) if given is None else given[k]
        names = (cellmap.plan_cells[k].name, cellmap.plan_cells[k + 1].name)
        turns.append(
            TurnPlan(
                k,
                *names,
                interval,
                source,
                R_L,
                proved_offset=proof.value,
                proved_offset_reason=proof.reason,
            )
        )
    return turns


def exit_events(trace: MissionTrace, cellmap: CellMap, turn_at: list[int]) -> dict[int, ExitEvent]:
    """The replay's exit event t* of each corner in ``turn_at`` (absent: never reached)."""
    out, start = {}, 0
    for k in range(max(turn_at, default=-1) + 1):
        face = cellmap.exit_face(k)
        (mx, my), (nx, ny) = face.midpoint, face.normal
        lx, ly = trace.leader[start:, 0], trace.leader[start:, 1]
        crossed = np.flatnonzero(nx * (lx - mx) + ny * (ly - my) + EXIT_CAPTURE >= -EVENT_TOL)
        if not crossed.size:
            break
        i = start + int(crossed[0])
        xl, yl, th = trace.leader[i]
        xf, yf, _ = trace.follower[i]
        _, y_f, _ = leader_frame()(xl, yl, th, xf, yf, 0.0)  # (2)
        if k in turn_at:
            lateral = abs(-ny * (xl - mx) + nx * (yl - my))
            t_before, t_after = float(trace.t[max(i - 1, 0)]), float(trace.t[i])
            out[k] = ExitEvent(k, t_before, t_after, float(abs(y_f)), float(lateral))
        start = i + 1
    return out


@dataclass(frozen=True)
class FollowerTube:
    """The follower's box tube over the mission, the corners' event intervals, and how the
    leader's inputs were bounded (``tube`` None: none could be built)."""

    tube: Reach | None
    events: dict[int, tuple[float, float]]
    how: str
    #: What a continuous-time ``tube`` was computed from, for :func:`follower_tube`'s
    #: ``previous`` (None: nothing to reuse).
    run: TubeRun | None = dataclasses.field(default=None, repr=False, compare=False)


def follower_tube(
    cellmap: CellMap,
    scenario: Scenario,
    trace: MissionTrace,
    *,
    margin: float,
    leader: LeaderTube | None = None,
    progress: Callable[[str], None] | None = None,
    previous: FollowerTube | None = None,
) -> FollowerTube:
    """One box tube of F from the map's start poses: :func:`viscert.mission.follower_tube.reach`,
    or for a sampled follower :func:`viscert.mission.sampled_tube.sampled_reach`.

    The leader's inputs and the exit events t* come from the proved ``leader`` tube when it
    enclosed the whole plan (the tube then runs to the end of the mission); otherwise from
    the replay (w_L sampled and widened by ``margin``, a stated margin; t* between two
    samples; the tube runs to the last corner). ``previous``: an earlier tube of this
    follower (e.g. for other corner radii), whose steps before the leader's inputs differ
    are reused (the same floats: :class:`viscert.mission.follower_tube.TubeRun`).
    """
    at = corners(cellmap)
    if leader is not None and leader.failure is None:
        events = {k: leader.exits[k] for k in at if k in leader.exits}
        t_end = leader.spans[-1].end[1]
        schedule = leader.schedule(t_end, SCHEDULE_WINDOW)
        how = "box reachability from the start poses; leader inputs from the proved leader tube"
    else:
        replayed = exit_events(trace, cellmap, at)
        events = {k: (e.t_before, e.t_after) for k, e in replayed.items()}
        sampled = leader_schedule(trace.t, trace.leader_inputs, margin=margin)
        t_end = min(max((hi for _, hi in events.values()), default=0.0), float(sampled.edges[-1]))
        schedule = sampled if events else None
        how = (
            "box reachability from the start poses; leader w_L sampled x"
            f" {margin:g} (stated margin: the leader tube failed)"
        )
    if schedule is None:
        return FollowerTube(None, events, how)
    if not scenario.time.continuous:
        how += "; sampled follower: held, delayed, noisy command bounded as a disturbance"
    params, start = scenario_vector(scenario), start_box(cellmap)
    tube = sampled_reach(
        scenario.law.kind,
        params,
        scenario.time,
        start,
        schedule,
        t_end,
        progress=progress,
        previous=None if previous is None else previous.run,
    )
    run = reach_run(scenario.law.kind, params, start, schedule, tube)
    return FollowerTube(tube, events, how, run if scenario.time.continuous else None)


def start_box(cellmap: CellMap) -> tuple[FloatArray, FloatArray]:
    """The box (lo, hi) of F's polar state (rho, theta, phi) at t = 0, around the start poses."""
    L, F = cellmap.start_leader, cellmap.start_follower
    centre = np.array(cartesian_to_polar()(*leader_frame()(L.x, L.y, L.theta, F.x, F.y, F.theta)))
    return centre - START_PAD, centre + START_PAD


def prove_offsets(cellmap: CellMap, follower: FollowerTube) -> dict[int, OffsetProof]:
    """Proved bounds of |y_F(t*)| per corner, read off the follower's tube over each event
    interval; a corner the leader never reaches, or the tube does not, gets no bound."""
    out = {k: OffsetProof(None, "the leader never reaches this corner") for k in corners(cellmap)}
    tube = follower.tube
    for k, (t0, t1) in follower.events.items():
        value = None if tube is None else tube.lateral_bound(t0, t1)
        if value is not None:
            out[k] = OffsetProof(value, follower.how, tube)
        else:
            failure = "no tube" if tube is None else tube.failure
            out[k] = OffsetProof(None, f"reach failed: {failure}", tube)
    return out


def with_replay(turns: list[TurnPlan], trace: MissionTrace, cellmap: CellMap) -> list[TurnPlan]:
    """The turns with the replay's measured offsets at t* beside the stated bound."""
    measured = exit_events(trace, cellmap, [t.index for t in turns])
    out = []
    for t in turns:
        event = measured.get(t.index)
        out.append(
            dataclasses.replace(
                t,
                replay_offset=None if event is None else event.follower_offset,
                replay_leader_offset=None if event is None else event.leader_offset,
            )
        )
    return out
