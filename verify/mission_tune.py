"""Per-cell certification of a corridor mission (Section IV): ``viscert tune --map``.

What is certified, and from what:

* **Turns** (18)-(19): R_L per corner is the midpoint of the sound interval of
  :func:`models.turning.turn_interval`, for a follower offset bound Y at the exit face that is
  (in this order) the user's ``follower_offset``, else w/2 (F anywhere in the cell: no
  assumption), else -- when w/2 leaves no safe R_L -- the offset |y_F(t*)| that the
  deterministic closed-loop replay shows, plus one robot radius r_0 (a stated margin, not a
  proof; the source is recorded per turn).
* **Leader bounds per cell**: u_LM is the map's; w_LM(cell) is the largest of the (17) turn
  rate sampled along the leader's own (deterministic) plan in that cell times
  ``LEADER_MARGIN`` (sampled, not proved), u_L / R_L of every corner arc touching the cell
  (exact), and the rate w_LM of the map of the lambda_1 point turn before the exit face
  (exact; see :mod:`models.leader_plan`).
* **Gains**: a larger leader box only shrinks the safe gain set, so the intersection of the
  per-cell regions is the worst cell's; :func:`verify.tuning.tune` is run once for it and the
  chosen (k1, k2) are certified for every cell with its own bounds (interval method).
* **Plan**: CERTIFIED iff every cell is and every turn is feasible; the replay
  (:func:`verify.mission.simulate_mission`) must then keep h_k <= 0, clear the walls, keep
  the line of sight and reach the goal -- a replay failure with certified parameters is
  reported as a contradiction (plan UNKNOWN), never hidden.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from models.cellmap import CellMap
from models.errors import ParameterError
from models.leader_plan import EXIT_CAPTURE, is_corner
from models.parameters import Gains, LeaderBounds, Scenario
from models.turning import TurnGeometry, TurnInterval, turn_interval
from verify.certificate import Certificate, Verdict
from verify.gains import DEFAULT_K1_MAX, DEFAULT_K2_MAX, GainRegion
from verify.mission import MissionTrace

#: Factor on the sampled in-cell (17) turn rate of the leader (a stated margin, not a proof).
LEADER_MARGIN = 1.25
#: Spacing [s] of the samples of the leader's rate and of the replay.
SAMPLE_DT = 0.01
#: A measured follower offset is widened by this many robot radii r_0.
OFFSET_MARGIN_R0 = 1.0
#: Rates closer than this [rad/s] to a corner arc's u_L / R_L belong to the arc.
ARC_ATOL = 1e-12
#: Slack [m] when locating the exit event in the samples.
EVENT_TOL = 1e-9

Progress = Callable[[str], None]


@dataclass(frozen=True)
class TurnPlan:
    """Corner k, between the k-th and (k+1)-th cells of the sequence."""

    index: int
    from_cell: str
    to_cell: str
    interval: TurnInterval
    #: "given", "anywhere in the cell" or "measured in the replay + r_0 (not proved)".
    offset_source: str
    R_L: float | None
    #: |y_F| and the leader's lateral offset from the face midpoint at t* in the replay.
    replay_offset: float | None = None
    replay_leader_offset: float | None = None

    @property
    def feasible(self) -> bool:
        return self.interval.feasible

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


@dataclass(frozen=True)
class MissionPlan:
    """Everything ``viscert tune --map`` reports; see :func:`plan_json` for the file form."""

    map_name: str
    map_digest: str
    scenario: Scenario  # the map's scenario with the chosen gains (w_LM: the worst cell's)
    k1: float
    k2: float
    margin: float
    eps_r: float | None
    eps_r_reason: str
    turns: tuple[TurnPlan, ...]
    cells: tuple[CellPlan, ...]
    verdict: Verdict
    reason: str
    replay: Mapping[str, float | bool]
    replay_problems: tuple[str, ...]
    trace: MissionTrace = field(repr=False, compare=False)

    @property
    def R_L(self) -> dict[int, float]:
        return {t.index: t.R_L for t in self.turns if t.R_L is not None}


def _corner_geometry(cellmap: CellMap, k: int, offset: float | None) -> TurnGeometry:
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
    return TurnGeometry(
        r0, cellmap.scenario.formation.r_d, width, next_width, follower_offset=offset, left=left
    )


def _corners(cellmap: CellMap) -> list[int]:
    n = len(cellmap.sequence)
    return [k for k in range(n - 1) if is_corner(cellmap.exit_face(k), cellmap.exit_face(k + 1))]


def _midpoint(interval: TurnInterval) -> float | None:
    if not interval.feasible or interval.R_L_min is None or interval.R_L_max is None:
        return None
    return 0.5 * (interval.R_L_min + interval.R_L_max)


def _placeholder(cellmap: CellMap, geom: TurnGeometry) -> float:
    """An R_L to replay an infeasible corner with (never reported as safe)."""
    zero = turn_interval(dataclasses.replace(geom, follower_offset=0.0))
    return _midpoint(zero) or 2.0 * cellmap.scenario.formation.r_d


def exit_offsets(
    trace: MissionTrace, cellmap: CellMap, corners: list[int]
) -> dict[int, tuple[float, float]]:
    """(|y_F| in L's frame, L's lateral offset from the face midpoint) at each exit event t*."""
    out, start = {}, 0
    for k in range(max(corners, default=-1) + 1):
        face = cellmap.exit_face(k)
        (mx, my), (nx, ny) = face.midpoint, face.normal
        lx, ly = trace.leader[start:, 0], trace.leader[start:, 1]
        crossed = np.flatnonzero(nx * (lx - mx) + ny * (ly - my) + EXIT_CAPTURE >= -EVENT_TOL)
        if not crossed.size:
            break
        i = start + int(crossed[0])
        xl, yl, th = trace.leader[i]
        xf, yf, _ = trace.follower[i]
        y_f = -math.sin(th) * (xf - xl) + math.cos(th) * (yf - yl)  # (2)
        if k in corners:
            out[k] = (abs(y_f), abs(-ny * (xl - mx) + nx * (yl - my)))
        start = i + 1
    return out


def leader_rates(
    trace: MissionTrace, cellmap: CellMap, R_L: Mapping[int, float]
) -> list[dict[str, float]]:
    """Per cell of the sequence: the sources of its w_LM (see the module docstring)."""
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
        sources = {"field_sampled": sampled, "field_bound": LEADER_MARGIN * sampled}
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


def _turns(
    cellmap: CellMap,
    follower_offset: float | None,
    measured: Mapping[int, tuple[float, float]],
) -> list[TurnPlan]:
    """Each corner's interval and R_L for the offset bound of the module docstring."""
    turns = []
    for k in _corners(cellmap):
        geom = _corner_geometry(cellmap, k, follower_offset)
        source = "given" if follower_offset is not None else "anywhere in the cell"
        interval = turn_interval(geom)
        if not interval.feasible and follower_offset is None and k in measured:
            y = measured[k][0] + OFFSET_MARGIN_R0 * cellmap.r_0
            interval = turn_interval(_corner_geometry(cellmap, k, y))
            source = "measured in the replay + r_0 (not proved)"
        R_L = _midpoint(interval)
        names = (cellmap.plan_cells[k].name, cellmap.plan_cells[k + 1].name)
        turns.append(TurnPlan(k, *names, interval, source, R_L))
    return turns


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
    the box are safe for the worst cell (from :func:`verify.tuning.tune`).
    """
    from verify.mission import simulate_mission
    from verify.tuning import tune

    if follower_offset is not None and not (
        math.isfinite(follower_offset) and follower_offset >= 0.0
    ):
        raise ParameterError("follower_offset", follower_offset, "a finite number >= 0 [m]")
    say = progress or (lambda _msg: None)
    base, corners = cellmap.scenario, _corners(cellmap)
    measured: dict[int, tuple[float, float]] = {}
    tuned, tuned_for, gains = None, -math.inf, base.gains
    for round_ in range(2 * len(corners) + 3):  # offsets settle corner by corner
        turns = _turns(cellmap, follower_offset, measured)
        R_L = {t.index: t.R_L or _placeholder(cellmap, t.interval.geometry) for t in turns}
        say(f"replay {round_ + 1}: R_L = {', '.join(f'{r:.4g}' for r in R_L.values()) or '-'}")
        trace = simulate_mission(
            cellmap, dataclasses.replace(base, gains=gains), R_L=R_L, sample_dt=SAMPLE_DT
        )
        sources = leader_rates(trace, cellmap, R_L)
        worst = max(_bound(s) for s in sources)
        if worst > tuned_for:
            say(f"tuning the gains for the worst cell: w_LM = {worst:.4g} rad/s")
            tuned = tune(
                _cell_scenario(base, worst, base.gains),
                k1_max=k1_max,
                k2_max=k2_max,
                u_FM=cellmap.u_FM,
                w_FM=cellmap.w_FM,
                progress=say,
            )
            tuned_for, gains = worst, Gains(tuned.k1, tuned.k2)
            continue
        new = exit_offsets(trace, cellmap, corners)
        if new == measured:
            break
        measured = new
    else:
        raise RuntimeError("the follower offsets did not settle (replay not deterministic?)")
    assert tuned is not None  # the first round always tunes (tuned_for = -inf)
    turns = [
        dataclasses.replace(
            t,
            replay_offset=measured.get(t.index, (None, None))[0],
            replay_leader_offset=measured.get(t.index, (None, None))[1],
        )
        for t in turns
    ]
    cells, regions = _certify_cells(cellmap, sources, tuned, tuned_for, gains, k1_max, k2_max, say)
    return _assemble(cellmap, map_digest, tuned, tuned_for, gains, turns, cells, trace)


def _certify_cells(
    cellmap: CellMap,
    sources: list[dict[str, float]],
    tuned: object,
    tuned_for: float,
    gains: Gains,
    k1_max: float,
    k2_max: float,
    say: Progress,
) -> tuple[list[CellPlan], dict[float, GainRegion]]:
    """Certify ``gains`` for every cell with its own bounds; one gain region per distinct w_LM."""
    from verify.certify import certify
    from verify.gains import gain_region

    certificates: dict[float, Certificate] = {tuned_for: tuned.certificate}  # type: ignore[attr-defined]
    regions: dict[float, GainRegion] = {}
    cells = []
    for j, (cell, src) in enumerate(zip(cellmap.plan_cells, sources, strict=True)):
        w = _bound(src)
        scenario = _cell_scenario(cellmap.scenario, w, gains)
        if w not in certificates:
            say(f"certifying cell '{cell.name}' (w_LM = {w:.4g} rad/s)")
            certificates[w] = certify(scenario, method="interval")
        if w not in regions:
            say(f"gain region of cell '{cell.name}'")
            regions[w] = gain_region(scenario, k1_max=k1_max, k2_max=k2_max, k2=gains.k2)
        cells.append(
            CellPlan(j, cell.name, scenario.leader.u_LM, w, dict(src), certificates[w], regions[w])
        )
    return cells, regions


def replay_problems(
    trace: MissionTrace, cellmap: CellMap, cells: list[CellPlan], turns: list[TurnPlan]
) -> list[str]:
    """What the replay contradicts: h_k, walls, contact, sight, goal, the bounds assumed."""
    problems = []
    if trace.max_h > 0.0:
        problems.append(f"max h_k = {trace.max_h:.4g} > 0 (L left the view or contact)")
    if trace.min_wall_clearance < 0.0:
        problems.append(f"wall clearance {trace.min_wall_clearance:.4g} m < 0 (collision)")
    if trace.min_separation < 2 * cellmap.r_0:
        problems.append(f"separation {trace.min_separation:.4g} m < 2 r_0 (robots touch)")
    if trace.occluded:
        problems.append("the line of sight F-L crosses a wall")
    if not trace.reached_goal:
        problems.append("the leader did not reach the goal")
    if trace.max_leader_turn_rate > max(c.w_LM for c in cells) * (1 + 1e-12):
        problems.append(f"leader |w_L| = {trace.max_leader_turn_rate:.4g} above every cell bound")
    for t in turns:
        Y = t.interval.geometry.offset
        if t.replay_offset is not None and t.replay_offset > Y:
            problems.append(f"turn {t.index}: |y_F(t*)| = {t.replay_offset:.4g} m > Y = {Y:.4g}")
    return problems


def _assemble(
    cellmap: CellMap,
    map_digest: str,
    tuned: object,
    tuned_for: float,
    gains: Gains,
    turns: list[TurnPlan],
    cells: list[CellPlan],
    trace: MissionTrace,
) -> MissionPlan:
    """The plan verdict: certified cells AND feasible turns, then the replay must agree."""
    bad_turns = [t for t in turns if not t.feasible]
    bad_cells = [c for c in cells if c.verdict is not Verdict.CERTIFIED]
    problems = replay_problems(trace, cellmap, cells, turns)
    if bad_turns:
        t = bad_turns[0]
        hint = t.interval.feasible_offset
        verdict, reason = (
            Verdict.REFUTED,
            f"turn {t.index} ({t.from_cell} -> {t.to_cell}) "
            + (
                f"infeasible: no safe R_L; feasible for --follower-offset <= {hint:.4g} m"
                if hint is not None
                else "infeasible for every follower offset"
            ),
        )
    elif any(c.verdict is Verdict.REFUTED for c in bad_cells):
        c = next(c for c in bad_cells if c.verdict is Verdict.REFUTED)
        verdict, reason = Verdict.REFUTED, f"cell '{c.name}': {c.certificate.reason}"
    elif bad_cells:
        verdict, reason = Verdict.UNKNOWN, f"cell '{bad_cells[0].name}' not decided"
    elif problems:
        verdict = Verdict.UNKNOWN
        reason = "BUG: the replay contradicts the certified plan: " + "; ".join(problems)
    else:
        verdict, reason = Verdict.CERTIFIED, "every cell certified, every turn feasible"
    ultimate = tuned.ultimate  # type: ignore[attr-defined]
    eps_reason = (
        ""
        if tuned.eps_r is not None
        # type: ignore[attr-defined]
        else (ultimate.reason if ultimate is not None else "law without an ultimate-set template")
    )
    return MissionPlan(
        map_name=cellmap.name,
        map_digest=map_digest,
        scenario=_cell_scenario(cellmap.scenario, tuned_for, gains),
        k1=gains.k1,
        k2=gains.k2,
        margin=min(c.certificate.margin for c in cells),
        eps_r=tuned.eps_r,  # type: ignore[attr-defined]
        eps_r_reason=eps_reason,
        turns=tuple(turns),
        cells=tuple(cells),
        verdict=verdict,
        reason=reason,
        replay=trace.summary(),
        replay_problems=tuple(problems),
        trace=trace,
    )
