"""The mission replay ends within its budget and says how; its horizon follows from the map.

Oracles: the leader cannot cover the chord from its start to the goal circle faster than at
its cruise speed u_L (17a), so the duration of a replay that reaches the goal is at least
that over u_L; the meter's step count against the budget; the trace's last sample against
the given horizon.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import tomllib
from pathlib import Path

import pytest
from viscert.cli.main import main
from viscert.invariance.budget import Budget, Outcome
from viscert.mission.simulation import (
    HORIZON_FACTOR,
    MISSION_BUDGET,
    mission_horizon,
    simulate_mission,
)
from viscert.models.cellmap import CellMap
from viscert.models.codegen import FloatArray
from viscert.models.errors import ParameterError
from viscert.models.leader_plan import leader_plan
from viscert.models.map_format import MAX_CELLS, default_map, default_map_text, parse_map
from viscert.models.parameters import Gains

#: A turning radius inside the built-in corner's safe interval.
GOOD_R_L = 3.0
#: Relative accuracy of an event time located on the dense output (rtol 1e-8 of the replay).
EVENT_RTOL = 1e-8
#: Length [m] of the plain hall of issue 10 (it needs more than the old fixed 200 s).
HALL_LENGTH = 100.0


def hall_map(length: float = HALL_LENGTH) -> CellMap:
    """One straight 3 m wide cell of ``length`` m, left through its east side."""
    data = tomllib.loads(default_map_text())
    data = copy.deepcopy(data)
    data["name"] = f"plain-hall-{length:g}"
    data["workspace"] = {"x_min_m": 0.0, "x_max_m": length, "y_min_m": 0.0, "y_max_m": 3.0}
    data["cells"] = [
        {"name": "hall", "x_min_m": 0.0, "x_max_m": length, "y_min_m": 0.0, "y_max_m": 3.0}
    ]
    data["plan"] = {**data["plan"], "sequence": ["hall"], "goal_side": "east"}
    data["plan"].pop("follower_offset_m", None)
    return parse_map(data)


def chord_time(cellmap: CellMap) -> float:
    """Time at u_L along the straight chord from L's start to the goal circle [s]."""
    plan = leader_plan(cellmap, {})
    start = cellmap.start_leader
    return (math.dist((start.x, start.y), plan.goal) - plan.goal_stop) / plan.u_L


def test_plain_100m_hall_reaches_the_goal() -> None:
    cellmap = hall_map()
    trace = simulate_mission(cellmap, R_L={})
    assert trace.outcome is Outcome.EVENT and trace.reached_goal, trace.outcome_reason
    duration = float(trace.t[-1])
    assert duration >= chord_time(cellmap)
    assert duration > 200.0  # the old fixed horizon would have cut this mission
    assert duration < trace.horizon == mission_horizon(cellmap, leader_plan(cellmap, {}))
    assert trace.steps <= MISSION_BUDGET.max_steps
    summary = trace.summary()
    assert summary["outcome"] == "event" and summary["horizon"] == trace.horizon


def test_horizon_grows_with_the_map_and_the_corner_radius() -> None:
    """HORIZON_FACTOR times the nominal time: longer halls, larger R_L -> longer horizons."""
    short, long_ = hall_map(20.0), hall_map(200.0)
    h_short = mission_horizon(short, leader_plan(short, {}))
    h_long = mission_horizon(long_, leader_plan(long_, {}))
    assert HORIZON_FACTOR * chord_time(short) <= h_short < h_long
    gap = HORIZON_FACTOR * (chord_time(long_) - chord_time(short))  # same legs, longer chord
    assert h_long - h_short == pytest.approx(gap, rel=1e-12)
    m = default_map()
    small, large = (mission_horizon(m, leader_plan(m, r)) for r in (GOOD_R_L, 1e6))
    assert large > small and math.isinf(mission_horizon(m, leader_plan(m, 1e308)))


@pytest.mark.parametrize(
    ("budget", "outcome"),
    [
        (Budget(max_steps=20, max_seconds=60.0), Outcome.CUT_STEPS),
        (Budget(max_steps=10**9, max_seconds=1e-6), Outcome.CUT_WALL),
    ],
)
def test_budget_cuts_the_replay_and_says_so(budget: Budget, outcome: Outcome) -> None:
    trace = simulate_mission(default_map(), R_L=GOOD_R_L, budget=budget)
    assert trace.outcome is outcome and trace.cut_short and not trace.reached_goal
    assert trace.steps <= budget.max_steps + 1
    assert outcome.value in trace.events[-1] and trace.outcome_reason in trace.events[-1]
    assert trace.summary()["outcome"] == outcome.value


def test_short_horizon_completes_without_the_goal() -> None:
    trace = simulate_mission(default_map(), R_L=GOOD_R_L, t_max=5.0)
    assert trace.outcome is Outcome.COMPLETED and not trace.reached_goal
    assert not trace.cut_short and "horizon" in trace.outcome_reason
    assert float(trace.t[-1]) == 5.0


def test_singular_gains_are_refused_before_any_replay() -> None:
    """k1 = 1e308 (u_F overflows at the start) is no longer a valid gain: the Scenario field
    table bounds gains, so the class is closed at the boundary (exit 2 on the command line)."""
    with pytest.raises(ParameterError, match="k1"):
        Gains(1e308, 3.0)


def test_stiff_gains_replay_ends_within_its_budget() -> None:
    """k1 = 1e6 (issue 10): the replay ends (sliding on |r| = r_d, not chattering)."""
    m = default_map()
    scenario = dataclasses.replace(m.scenario, gains=Gains(1e6, 3.0))
    trace = simulate_mission(m, scenario, R_L=GOOD_R_L, sample_dt=0.01)
    assert trace.steps <= MISSION_BUDGET.max_steps + 1
    assert trace.reached_goal or trace.cut_short, trace.outcome_reason


def test_cli_check_mission_with_stiff_gains_exits_cleanly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``check-mission --k1 1e6``: an answer (exit 0, 1 or 3) with one JSON, no traceback."""
    args = ["check-mission", "--k1", "1e6", "--k2", "3", "--R-L", "1.0", "--json"]
    code = main([*args, "--out", str(tmp_path)])
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert code in (0, 1, 3) and data["verdict"] in ("certified", "refuted", "unknown")
    assert "Traceback" not in captured.err
    assert Outcome(data["replay"]["outcome"]) in Outcome
    if data["verdict"] == "unknown":
        assert "BUG" not in data["reason"]


def test_law_failing_mid_run_ends_as_singular(monkeypatch: pytest.MonkeyPatch) -> None:
    """The scalar law raises where it is undefined (1 / sqrt(0)): SINGULAR, not a crash."""
    import viscert.mission.simulation as simulation

    regular = simulation._Mission.rhs

    def failing(
        self: simulation._Mission, t: float, z: FloatArray, mode: simulation._Mode
    ) -> list[float]:
        if t > 1.0:
            raise ZeroDivisionError("float division by zero")
        return regular(self, t, z, mode)

    monkeypatch.setattr(simulation._Mission, "rhs", failing)
    trace = simulate_mission(default_map(), R_L=GOOD_R_L)
    assert trace.outcome is Outcome.SINGULAR and "ZeroDivisionError" in trace.outcome_reason
    assert not trace.reached_goal and float(trace.t[-1]) <= 1.0 + 1e-9


def test_huge_corner_radius_is_cut_by_the_budget_not_a_crash() -> None:
    """R_L = 1e308 (issue 10): the arc never ends, the horizon overflows; the steps end it."""
    budget = Budget(max_steps=2_000, max_seconds=60.0)
    trace = simulate_mission(default_map(), R_L=1e308, budget=budget)
    assert math.isinf(trace.horizon) and trace.outcome is Outcome.CUT_STEPS
    assert not trace.reached_goal and trace.steps <= budget.max_steps + 1
    assert float(trace.t[-1]) > 0.0


def test_sample_budget_cuts_the_replay(monkeypatch: pytest.MonkeyPatch) -> None:
    import viscert.mission.simulation as simulation

    monkeypatch.setattr(simulation, "MAX_SAMPLES", 100)
    trace = simulate_mission(default_map(), R_L=GOOD_R_L, sample_dt=0.01)
    assert trace.outcome is Outcome.CUT_STEPS and "sample budget" in trace.outcome_reason
    assert trace.t.size == 101 and not trace.reached_goal


def test_chunked_clearances_equal_the_whole_array(monkeypatch: pytest.MonkeyPatch) -> None:
    """Brute force: the wall clearance of every sample, in one call, vs the chunked trace."""
    import viscert.mission.simulation as simulation

    monkeypatch.setattr(simulation, "CHUNK", 7)
    m = default_map()
    trace = simulate_mission(m, R_L=GOOD_R_L)
    assert trace.t.size > 7
    whole = m.clearance(trace.follower[:, 0], trace.follower[:, 1])
    assert (trace.follower_clearance == whole).all()
    assert (trace.leader_clearance == m.clearance(trace.leader[:, 0], trace.leader[:, 1])).all()


def chain_map(cells: int) -> CellMap:
    """``cells`` straight 3 m cells in a row (a long sequence without corners)."""
    data = copy.deepcopy(tomllib.loads(default_map_text()))
    length = 3.0 * cells
    data["workspace"] = {"x_min_m": 0.0, "x_max_m": length, "y_min_m": 0.0, "y_max_m": 3.0}
    data["cells"] = [
        {
            "name": f"c{i}",
            "x_min_m": 3.0 * i,
            "x_max_m": 3.0 * (i + 1),
            "y_min_m": 0.0,
            "y_max_m": 3.0,
        }
        for i in range(cells)
    ]
    data["plan"].update(sequence=[f"c{i}" for i in range(cells)], goal_side="east")
    data["start"]["leader"].update(x_m=2.5, y_m=1.5)
    data["start"]["follower"].update(x_m=0.6, y_m=1.5, theta_deg=0.0)
    return parse_map(data)


def test_long_chain_reaches_the_goal() -> None:
    """The longest chain a map may hold: the leader passes through the goal circle; no step
    may jump over it."""
    cellmap = chain_map(MAX_CELLS)
    trace = simulate_mission(cellmap, R_L={})
    assert trace.outcome is Outcome.EVENT and trace.reached_goal, trace.outcome_reason
    assert sum("enters" in e for e in trace.events) == MAX_CELLS - 1
    # L starts on the centre line heading at the goal: its path IS the chord (closed form)
    assert float(trace.t[-1]) == pytest.approx(chord_time(cellmap), rel=EVENT_RTOL)
    assert float(trace.t[-1]) < trace.horizon
