"""The leader tube of viscert.mission.leader_tube: tries to break its soundness claim.

Oracles: the deterministic mission replay (viscert.mission.simulation; the leader does not depend
on F),
whose sampled (u_L, w_L) must lie in every schedule window that holds the sample, whose |w_L|
in a cell's field phase must not exceed the proved ``field_bound`` and whose exit, E and goal
events must lie in the tube's event intervals; the mirror image of the default map (a left
turn), whose tube must be the mirror of the right turn's; and, for the approach-coordinate
law the tube integrates, the global law (17) of ``leader_field_exprs`` evaluated in mpmath,
with the rates of (rho_L, psi_L, e) differentiated numerically along the motion (1).

After a failure the schedule stops at the last span's earliest end (a test reproduces the
bug this fixed: a schedule that reached the latest end).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import tomllib
from collections.abc import Callable
from typing import Any, TypeAlias

import mpmath as mp
import numpy as np
import pytest
import sympy as sp
import viscert.mission.leader_tube as leader_reach
from numpy.typing import NDArray
from viscert.mission.follower_tube import LeaderSchedule
from viscert.mission.leader_tube import LeaderTube, Span, leader_tube
from viscert.mission.simulation import MissionTrace, simulate_mission
from viscert.models.cellmap import CellMap, Pose
from viscert.models.leader_plan import (
    APPROACH_ARGS,
    EXIT_CAPTURE,
    FACE_ARGS,
    FIELD_ARGS,
    LAW_ARGS,
    approach_frame_law,
    face_frame_law,
    leader_field_exprs,
)
from viscert.models.map_format import default_map, default_map_text, parse_map

#: An mpmath number. mp.mpf is a class made per context at run time, with operators added by
#: exec: pyright sees neither, so the oracle's numbers are typed loosely.
Mpf: TypeAlias = Any

FloatArray = NDArray[np.float64]

#: The corner radius of the brief (inside the safe interval (19) of the default map).
R_L = {0: 3.42}
#: Replay sample spacing [s] and the schedule window [s] (the certifier's SCHEDULE_WINDOW).
REPLAY_DT = 0.01
WINDOW = 0.2
#: The replay is integrated by DOP853 at rtol 1e-8, atol 1e-10: its samples of w_L [rad/s]
#: and its event times [s] are off by far less than this (the oracle's own error).
REPLAY_ATOL = 1e-7
#: Event times are printed with 3 decimals in trace.events: half a unit of the last digit.
EVENT_ROUNDING = 5e-4
#: A sample with |n.(p - m) + EXIT_CAPTURE| below this [m] is the hand-over event itself
#: (neighbouring samples are u_L * REPLAY_DT = 3 mm away from the line).
CROSS_TOL = 1e-6
#: Non-vacuity: a proved field bound is at most this factor above the sampled maximum, and
#: an exit interval at most EXIT_WIDTH [s] wide.
TIGHTNESS = 1.5
EXIT_WIDTH = 0.1
#: The mirror map's tube equals the right turn's, mirrored, up to interval rounding.
MIRROR_RTOL = 1e-9
#: Working precision [digits] of the mpmath oracle of the law and its agreement bound.
MP_DPS = 40
LAW_ATOL = 1e-30
#: Random points of the law check and random boxes of the interval check.
LAW_POINTS = 40
BOX_TRIALS = 30
BOX_POINTS = 20
#: Every AT_STRIDE-th replay sample is also looked up through LeaderSchedule.at.
AT_STRIDE = 25
#: The tube's field-phase time limit in the failure test [s]: above the first field's ~9.9 s
#: from the near start, below the second field's ~21.4 s.
SHORT_FIELD_TIME = 15.0

EVENT = re.compile(r"^(?P<t>\d+\.\d+): leader (?P<what>enters|at E|reached the goal)")


# --------------------------------------------------------------------------- maps


def _map_data() -> dict[str, Any]:
    """A fresh dict of the default map's TOML (edited, then validated by parse_map)."""
    return tomllib.loads(default_map_text())


def mirrored_map() -> CellMap:
    """The default map reflected in y = 0: the same corridor with a LEFT turn."""
    data = _map_data()
    ws = data["workspace"]
    ws["y_min_m"], ws["y_max_m"] = -ws["y_max_m"], -ws["y_min_m"]
    for cell in data["cells"]:
        cell["y_min_m"], cell["y_max_m"] = -cell["y_max_m"], -cell["y_min_m"]
    data["plan"]["goal_side"] = "north"
    for who in ("leader", "follower"):
        pose = data["start"][who]
        pose["y_m"], pose["theta_deg"] = -pose["y_m"], -pose["theta_deg"]
    return parse_map(data)


def moved_start_map(x: float, y: float, theta_deg: float) -> CellMap:
    """The default map with L starting at (x, y, theta); F moved rigidly with L (still in K)."""
    data = _map_data()
    lead, foll = data["start"]["leader"], data["start"]["follower"]
    dx, dy = foll["x_m"] - lead["x_m"], foll["y_m"] - lead["y_m"]
    turn = math.radians(theta_deg - lead["theta_deg"])
    foll["x_m"] = x + math.cos(turn) * dx - math.sin(turn) * dy
    foll["y_m"] = y + math.sin(turn) * dx + math.cos(turn) * dy
    foll["theta_deg"] += theta_deg - lead["theta_deg"]
    lead.update(x_m=x, y_m=y, theta_deg=theta_deg)
    return parse_map(data)  # validated: both in free space, F sees L


# --------------------------------------------------------------------------- replay oracle


def replay(cellmap: CellMap) -> MissionTrace:
    """The mission with the map's own scenario (F does not affect L) to the goal."""
    return simulate_mission(cellmap, cellmap.scenario, R_L=R_L, sample_dt=REPLAY_DT)


def event_times(trace: MissionTrace) -> dict[str, float]:
    """'enters', 'at E', 'reached the goal' -> the printed time [s] of the first such event."""
    out: dict[str, float] = {}
    for line in trace.events:
        if (hit := EVENT.match(line)) is not None:
            out.setdefault(hit["what"], float(hit["t"]))
    return out


def crossing_time(cellmap: CellMap, trace: MissionTrace) -> float:
    """t* of the replay: the first sample on the hand-over line n.(p - m) = -EXIT_CAPTURE."""
    face = cellmap.exit_face(0)
    (mx, my), (nx, ny) = face.midpoint, face.normal
    g = nx * (trace.leader[:, 0] - mx) + ny * (trace.leader[:, 1] - my) + EXIT_CAPTURE
    on_line = np.flatnonzero(np.abs(g) < CROSS_TOL)
    assert on_line.size, "the replay never reaches the hand-over line"
    assert (g[: on_line[0]] < 0.0).all()  # the leader approaches from inside the cell
    return float(trace.t[on_line[0]])


def windows_holding(schedule: LeaderSchedule, t: FloatArray) -> list[NDArray[np.intp]]:
    """For each sample time, the index of the first and last closed window [e_j, e_j+1] with t.

    (A sample on an edge lies in two windows, and each must enclose it.)
    """
    n = len(schedule.u)
    first = np.clip(np.searchsorted(schedule.edges, t, side="left") - 1, 0, n - 1)
    last = np.clip(np.searchsorted(schedule.edges, t, side="right") - 1, 0, n - 1)
    return [first, last]


def assert_schedule_holds(schedule: LeaderSchedule, trace: MissionTrace, t_end: float) -> int:
    """Every replay sample with t <= t_end in every window holding it; returns the count."""
    keep = trace.t <= t_end
    t, (u, w) = trace.t[keep], trace.leader_inputs[keep].T
    holding = windows_holding(schedule, t)
    # The public query agrees with this selection off the edges (at(t, t) refuses an edge).
    for i in np.flatnonzero(~np.isin(t, schedule.edges))[::AT_STRIDE]:
        j = holding[0][i]
        want = (tuple(schedule.u[j]), tuple(schedule.w[j]))
        assert schedule.at(float(t[i]), float(t[i])) == want
    for j in holding:
        assert (schedule.edges[j] <= t + REPLAY_ATOL).all()
        assert (t <= schedule.edges[j + 1] + REPLAY_ATOL).all()
        outside_u = (u < schedule.u[j, 0]) | (u > schedule.u[j, 1])
        outside_w = (w < schedule.w[j, 0] - REPLAY_ATOL) | (w > schedule.w[j, 1] + REPLAY_ATOL)
        bad = np.flatnonzero(outside_u | outside_w)
        if bad.size:
            i, win = bad[0], j[bad[0]]
            raise AssertionError(
                f"replay (u_L, w_L) = ({u[i]}, {w[i]}) at t = {t[i]} outside the window from "
                f"{schedule.edges[win]:.1f} s: u {schedule.u[win]}, w {schedule.w[win]}"
            )
    return int(keep.sum())


def phase_masks(cellmap: CellMap, trace: MissionTrace) -> dict[str, NDArray[np.bool_]]:
    """Samples of each phase, told apart by the inputs the plan gives there."""
    u, w = trace.leader_inputs.T
    arc_rate = cellmap.u_L / R_L[0]
    turning = u == 0.0
    arc = (u > 0.0) & (np.abs(w) == arc_rate)
    field = (u > 0.0) & ~arc
    x, y = trace.leader[:, 0], trace.leader[:, 1]
    out = {"point turn": turning, "arc": arc}
    for k, cell in enumerate(cellmap.plan_cells):
        out[f"field {k}"] = field & cell.contains(x, y)
    return out


def check_tube_against_replay(cellmap: CellMap, tube: LeaderTube, trace: MissionTrace) -> None:
    """All containment claims of a complete tube of a one-corner map, against its replay."""
    assert tube.failure is None
    assert trace.reached_goal
    assert [(s.kind, s.cell) for s in tube.spans] == [
        ("field", 0),
        ("point turn", 0),
        ("arc", 0),
        ("field", 1),
    ]
    assert tube.complete_cells == frozenset({0, 1})
    assert set(tube.exits) == {0}
    _check_span_order(tube.spans)
    events = event_times(trace)
    masks = phase_masks(cellmap, trace)

    # The exit event t*: from the trace's own event sample, and as printed.
    t_star = crossing_time(cellmap, trace)
    assert abs(t_star - events["enters"]) <= EVENT_ROUNDING
    lo, hi = tube.exits[0]
    assert lo - REPLAY_ATOL <= t_star <= hi + REPLAY_ATOL
    assert hi - lo <= EXIT_WIDTH
    assert tube.spans[0].end == tube.exits[0]

    # E and the goal lie in the end intervals of the arc and the last field.
    for span, name in ((tube.spans[2], "at E"), (tube.spans[3], "reached the goal")):
        assert span.end[0] - REPLAY_ATOL <= events[name] - EVENT_ROUNDING
        assert events[name] + EVENT_ROUNDING <= span.end[1] + REPLAY_ATOL

    # Each phase's samples lie in its span's time hull and have its inputs.
    for span, name in zip(tube.spans, ("field 0", "point turn", "arc", "field 1"), strict=True):
        t = trace.t[masks[name]]
        assert t.size > 10, f"no replay samples of the {name} phase"
        assert span.start[0] - REPLAY_ATOL <= t.min() and t.max() <= span.end[1] + REPLAY_ATOL
        u, w = trace.leader_inputs[masks[name]].T
        assert ((span.u[0] <= u) & (u <= span.u[1])).all()
        assert ((span.w[0] - REPLAY_ATOL <= w) & (w <= span.w[1] + REPLAY_ATOL)).all()

    # The proved per-cell bound of |w_L| in the field phase, and that it is not vacuous.
    for k in (0, 1):
        sampled = float(np.abs(trace.leader_inputs[masks[f"field {k}"], 1]).max())
        bound = tube.field_bound(k)
        assert bound is not None
        assert sampled <= bound + REPLAY_ATOL
        assert bound <= TIGHTNESS * sampled

    # The schedule encloses every sample up to the end of the last span.
    covered = tube.spans[-1].end[1]
    schedule = tube.schedule(covered, WINDOW)
    assert schedule is not None
    assert schedule.edges[-1] >= trace.t[-1]
    assert assert_schedule_holds(schedule, trace, covered) == trace.t.size
    sampled = float(np.abs(trace.leader_inputs[:, 1]).max())
    assert np.abs(schedule.w).max() <= TIGHTNESS * sampled  # not vacuous


def _check_span_order(spans: tuple[Span, ...]) -> None:
    assert spans[0].start == (0.0, 0.0)
    for span in spans:
        assert span.start[0] <= span.start[1] and span.end[0] <= span.end[1]
        assert span.start[0] <= span.end[0] and span.start[1] <= span.end[1]
    for before, after in itertools.pairwise(spans):
        # The next phase starts when this one ends: the two intervals meet.
        assert after.start[0] <= before.end[1] and before.end[0] <= after.start[1]
        assert after.start[0] >= before.start[0]


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def default_case() -> tuple[CellMap, LeaderTube, MissionTrace]:
    m = default_map()
    return m, leader_tube(m, R_L), replay(m)


@pytest.fixture(scope="module")
def left_case() -> tuple[CellMap, LeaderTube, MissionTrace]:
    m = mirrored_map()
    return m, leader_tube(m, R_L), replay(m)


@pytest.fixture(scope="module")
def moved_case() -> tuple[CellMap, LeaderTube, MissionTrace]:
    m = moved_start_map(5.0, 1.9, -15.0)  # nearer the wall, heading 15 deg to the right
    return m, leader_tube(m, R_L), replay(m)


# --------------------------------------------------------------------------- 1: default map


def test_default_tube_encloses_the_replay(default_case) -> None:
    m, tube, trace = default_case
    check_tube_against_replay(m, tube, trace)


def test_default_tube_turns_right(default_case) -> None:
    """The corner of the default map is a right turn: w_L < 0 in the point turn and the arc."""
    m, tube, _ = default_case
    point, arc = tube.spans[1], tube.spans[2]
    assert point.w == (-m.scenario.leader.w_LM,) * 2 and point.u == (0.0, 0.0)
    assert arc.w == (-m.u_L / R_L[0],) * 2


# --------------------------------------------------------------------------- 3: other maps


@pytest.mark.parametrize("case", ["left_case", "moved_case"])
def test_variant_tube_encloses_the_replay(case, request) -> None:
    m, tube, trace = request.getfixturevalue(case)
    check_tube_against_replay(m, tube, trace)


def test_mirrored_tube_is_the_mirror_image(left_case, default_case) -> None:
    """Reflecting the map in y = 0 negates w_L and leaves every time interval unchanged."""
    _, tube, _ = left_case
    _, right, _ = default_case
    assert tube.spans[2].w[0] > 0.0  # a left turn
    for got, want in zip(tube.spans, right.spans, strict=True):
        np.testing.assert_allclose(got.start, want.start, rtol=MIRROR_RTOL)
        np.testing.assert_allclose(got.end, want.end, rtol=MIRROR_RTOL)
        np.testing.assert_allclose(got.w, (-want.w[1], -want.w[0]), rtol=MIRROR_RTOL)
    np.testing.assert_allclose(tube.exits[0], right.exits[0], rtol=MIRROR_RTOL)


# --------------------------------------------------------------------------- 2: the law


def _mp_wrap(a: Mpf) -> Mpf:
    return mp.pi - mp.fmod(mp.fmod(mp.pi - a, 2 * mp.pi) + 2 * mp.pi, 2 * mp.pi)


MP_MODULES = [{"wrap": _mp_wrap}, "mpmath"]


@dataclasses.dataclass(frozen=True)
class MpLaw:
    """The symbolic laws as mpmath callables (the forms under test and the global oracle)."""

    face: Callable[..., list[Mpf]]
    approach: Callable[..., list[Mpf]]
    w: Callable[..., Mpf]
    varphi: Callable[..., Mpf]

    @classmethod
    def build(cls) -> MpLaw:
        face_rates, face_w = face_frame_law()
        rates, w = approach_frame_law()
        _, varphi, w_global = leader_field_exprs()
        return cls(
            sp.lambdify(FACE_ARGS, [*face_rates, face_w], modules=MP_MODULES),
            sp.lambdify(APPROACH_ARGS, [*rates, w], modules=MP_MODULES),
            sp.lambdify(LAW_ARGS, w_global, modules=MP_MODULES),
            sp.lambdify(FIELD_ARGS, varphi, modules=MP_MODULES),
        )


def law_residuals(law: MpLaw, state: tuple[Mpf, ...]) -> dict[str, tuple[Mpf, Mpf]]:
    """(form under test, oracle) pairs at one point (rho, psi, e, c_x, c_y, psi_p, u, k)."""
    rho, psi, e, cx, cy, psi_p, u, k = state
    # (rho_L, psi_L, e) -> (a, b) -> the global pose.
    a, b = -rho * mp.cos(psi), -rho * mp.sin(psi)
    X = cx + a * mp.cos(psi_p) - b * mp.sin(psi_p)
    Y = cy + a * mp.sin(psi_p) + b * mp.cos(psi_p)
    theta = law.varphi(X, Y, cx, cy, psi_p) + e
    w_ref = law.w(X, Y, theta, cx, cy, psi_p, u, k)
    da, db, de_face, w_face = law.face(a, b, e, u, k)
    drho, dpsi, de, w_app = law.approach(rho, psi, e, u, k)
    vx, vy = u * mp.cos(theta), u * mp.sin(theta)

    def face_xy(s: Mpf) -> tuple[Mpf, Mpf]:
        """(a, b) of L after s seconds of the motion (1) at the current heading."""
        x, y = X + s * vx - cx, Y + s * vy - cy
        return x * mp.cos(psi_p) + y * mp.sin(psi_p), -x * mp.sin(psi_p) + y * mp.cos(psi_p)

    def heading_error(s: Mpf) -> Mpf:
        """theta_L - varphi_L after s seconds, theta_L turning at w_L."""
        return theta + s * w_ref - law.varphi(X + s * vx, Y + s * vy, cx, cy, psi_p)

    return {
        "a'": (da, u * mp.cos(theta - psi_p)),
        "b'": (db, u * mp.sin(theta - psi_p)),
        "rho' (chain rule)": (drho, (a * da + b * db) / rho),
        "psi' (chain rule)": (dpsi, (a * db - b * da) / rho**2),
        "rho' (along (1))": (drho, mp.diff(lambda s: mp.hypot(*face_xy(s)), 0)),
        "psi' (along (1))": (dpsi, mp.diff(lambda s: mp.atan2(-face_xy(s)[1], -face_xy(s)[0]), 0)),
        "w_L (approach)": (w_app, w_ref),
        "w_L (face)": (w_face, w_ref),
        "e' (approach)": (de, -k * e),
        "e' (face)": (de_face, -k * e),
        # (17b): e' = w_L - varphidot = -k_L e, varphidot along L's own motion.
        "w_L - varphidot": (mp.diff(heading_error, 0), -k * e),
    }


def test_approach_law_is_the_global_law() -> None:
    """(rho_L, psi_L, e) rates and w_L of the approach law against the global (17), in mpmath.

    Oracles: rho' and psi' from a', b' of face_frame_law (the chain rule), and the
    derivatives of rho_L(X, Y), psi_L(X, Y) and e = theta_L - varphi_L(X, Y) along the motion
    (1) with theta' = w_L of leader_field_exprs, by numerical differentiation: e' = -k_L e.
    """
    law = MpLaw.build()
    rng = np.random.default_rng(20240611)
    with mp.workdps(MP_DPS):
        for _ in range(LAW_POINTS):
            state = (
                rng.uniform(0.05, 6.0),  # rho_L: from near the centre to across the cell
                rng.uniform(-3.0, 3.0),  # psi_L
                rng.uniform(-3.0, 3.0),  # e, |e| < pi
                rng.uniform(-10.0, 10.0),  # the field centre
                rng.uniform(-10.0, 10.0),
                rng.uniform(-3.1, 3.1),  # psi_p
                rng.uniform(0.1, 0.5),  # u_L
                rng.uniform(0.5, 2.0),  # k_L
            )
            residuals = law_residuals(law, tuple(mp.mpf(v) for v in state))
            for name, (got, want) in residuals.items():
                assert abs(got - want) <= LAW_ATOL, f"{name} at {state}: {got} != {want}"


def test_interval_w_encloses_the_law_over_random_boxes() -> None:
    """The tube's enclosure of w_L (17) over a box holds the law at points of the box."""
    _, w = approach_frame_law()
    point = sp.lambdify(APPROACH_ARGS, w, modules="math")
    m = default_map()
    rng = np.random.default_rng(5)
    for _ in range(BOX_TRIALS):
        centre = np.array([rng.uniform(0.05, 6.0), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)])
        half = rng.uniform(0.0, 0.05, 3) * np.array([centre[0], 1.0, 1.0])
        box = (centre - half, centre + half)
        lo, hi = leader_reach._w_over(box, m.u_L, m.k_L)
        for p in rng.uniform(box[0], box[1], size=(BOX_POINTS, 3)):
            value = point(*p, m.u_L, m.k_L)
            assert lo <= value <= hi, f"w_L = {value} at {p} outside [{lo}, {hi}]"


# --------------------------------------------------------------------------- 4: failure


@pytest.fixture(scope="module")
def short_case() -> tuple[CellMap, LeaderTube, MissionTrace]:
    """The near start with a field time limit the second field exceeds (a failed tube)."""
    m = moved_start_map(9.0, 1.5, 0.0)  # near the corner: a short first field
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(leader_reach, "MAX_FIELD_TIME", SHORT_FIELD_TIME)
        tube = leader_tube(m, R_L)
    return m, tube, replay(m)


def test_tube_that_stops_in_the_second_field(short_case) -> None:
    """Cell 0 proved, cell 1 not, no schedule past the covered time, and the covered part
    up to the exit event still encloses the replay."""
    m, tube, trace = short_case
    assert tube.failure is not None and "leg 1" in tube.failure
    assert f"{SHORT_FIELD_TIME:g} s" in tube.failure
    assert [s.kind for s in tube.spans] == ["field", "point turn", "arc"]
    assert tube.complete_cells == frozenset({0})
    assert tube.field_bound(1) is None
    bound = tube.field_bound(0)
    assert bound is not None
    masks = phase_masks(m, trace)
    assert np.abs(trace.leader_inputs[masks["field 0"], 1]).max() <= bound + REPLAY_ATOL
    lo, hi = tube.exits[0]
    assert lo - REPLAY_ATOL <= crossing_time(m, trace) <= hi + REPLAY_ATOL
    # Past the covered time the leader's inputs are unknown to the tube: no schedule.
    covered = tube.spans[-1].end[1]
    assert tube.schedule(covered + WINDOW, WINDOW) is None
    assert tube.schedule(float(trace.t[-1]), WINDOW) is None
    # Up to the exit event (as the certifier asks) the schedule exists and holds the replay.
    schedule = tube.schedule(hi, WINDOW)
    assert schedule is not None
    assert assert_schedule_holds(schedule, trace, float(schedule.edges[-1])) > 0


def test_failed_tube_schedule_covers_only_enclosed_phases(short_case) -> None:
    """After a failure the unenclosed next phase may start at the last span's *earliest* end:
    no schedule reaches past it, and the one up to it holds the replay (a schedule up to the
    latest end once claimed only the arc's w_L in the window holding t_E)."""
    _, tube, trace = short_case
    arc = tube.spans[-1]
    assert tube.schedule(arc.end[1], WINDOW) is None
    schedule = tube.schedule(arc.end[0], WINDOW)
    assert schedule is not None and schedule.edges[-1] == arc.end[0]
    assert_schedule_holds(schedule, trace, float(schedule.edges[-1]))


def test_tube_fails_for_a_start_heading_against_the_field() -> None:
    """L starting on the axis heading away from the exit: |e| = pi, the tube stops at once."""
    m = default_map()
    backwards = dataclasses.replace(m, start_leader=Pose(4.0, 1.5, math.pi))
    tube = leader_tube(backwards, R_L)
    assert tube.failure is not None and "leg 0" in tube.failure
    assert tube.spans == () and tube.exits == {}
    assert tube.field_bound(0) is None and tube.field_bound(1) is None
    assert tube.schedule(1.0, WINDOW) is None
