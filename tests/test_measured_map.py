"""The built-in map runs the law a camera-only follower can run (los-measured), and ``make run``
(``viscert tune --map``) certifies it: the plan, its cells re-certified independently, and the
ROS 2 parameters that name the law."""

from __future__ import annotations

import dataclasses

import pytest
from viscert.invariance.certificate import Verdict
from viscert.invariance.certify import certify
from viscert.invariance.sampling import falsify
from viscert.mission.plan import MissionPlan
from viscert.mission.tune import tune_mission
from viscert.models.map_format import default_map
from viscert.models.parameters import DEFAULT_LAW, FollowerLaw, Gains, LawKind, LeaderBounds
from viscert.report.params_files import dumps_ros_yaml, ros_parameters

#: Sampling grid of the independent re-check of each cell (points per free coordinate).
GRID = 41


@pytest.fixture(scope="module")
def plan() -> MissionPlan:
    return tune_mission(default_map())


def test_the_built_in_map_names_the_measured_law() -> None:
    assert DEFAULT_LAW is LawKind.LOS_MEASURED
    assert default_map().scenario.law.kind is LawKind.LOS_MEASURED


def test_make_run_certifies_the_built_in_map_under_its_law(plan: MissionPlan) -> None:
    assert plan.verdict is Verdict.CERTIFIED, plan.reason
    assert plan.scenario.law.kind is LawKind.LOS_MEASURED
    assert all(c.verdict is Verdict.CERTIFIED for c in plan.cells)
    values = dict(
        line.strip().split(": ", 1)
        for line in dumps_ros_yaml(ros_parameters(plan)).splitlines()[2:]
    )
    assert values["law"] == '"los-measured"' and values["certified"] == "true"
    # Each cell again, from scratch: the interval certifier at the plan's gains and the cell's
    # leader bound, and the dense falsifier finds no boundary point with hdot >= 0.
    m = default_map()
    for cell in plan.cells:
        leader = LeaderBounds(m.scenario.leader.u_LM, cell.w_LM, m.scenario.leader.forward_only)
        sc = dataclasses.replace(m.scenario, gains=Gains(plan.k1, plan.k2), leader=leader)
        assert certify(sc, method="interval").verdict is Verdict.CERTIFIED, cell.name
        assert max(smp.margin for smp in falsify(sc, grid=GRID)) < 0.0, cell.name


def test_the_measured_law_needs_k2_to_beat_k1_where_the_paper_law_does_not() -> None:
    """Beyond r_d the speed term k1 (1 - r_d/r) sin(alpha) of the measured law pushes out of the
    side faces; at r = L_s with k1 = 4 it beats k2 alpha = 0.6 (refuted), while the paper's law,
    whose side faces only need k2 > w_LM / alpha = 0.573, certifies the same gains."""
    m = default_map()
    sc = dataclasses.replace(m.scenario, gains=Gains(4.0, 1.146))
    assert max(smp.margin for smp in falsify(sc, grid=GRID)) > 0.0
    assert certify(sc, method="interval").verdict is not Verdict.CERTIFIED
    paper = dataclasses.replace(sc, law=FollowerLaw(LawKind.LOS))
    assert certify(paper, method="interval").verdict is Verdict.CERTIFIED
