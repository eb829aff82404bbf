"""The ultimate-set search that stops a trial at its first unproved face (shells first)
returns what bounding every face of every trial in order returns (issue 13: a speed-up of
a proof must not change it)."""

from __future__ import annotations

import dataclasses
import math

import pytest
from viscert.invariance import ultimate
from viscert.invariance.branch_and_bound import bound_face
from viscert.invariance.certificate import Verdict
from viscert.invariance.ultimate import UltimateSet, certify_ultimate
from viscert.models.map_format import default_map
from viscert.models.numeric import face_model
from viscert.models.parameters import Gains, LeaderBounds, Scenario
from viscert.models.ultimate import attraction_shells, ultimate_faces


def _every_face(scenario: Scenario) -> UltimateSet:
    """The search as it was: every face of each trial bound, in order, until one trial is
    proved; the last trial's results reported otherwise."""
    found = ultimate.candidate(scenario)
    assert found is not None
    alpha, r_d, r_0 = scenario.sensor.alpha, scenario.formation.r_d, scenario.formation.r_0
    e_room = min(r_d - 2 * r_0, scenario.sensor.front_distance - r_d) * (1 - ultimate.ROOM_INSET)
    eps_paper, last = ultimate.paper_eps_r(scenario), ()
    for phi_inflation, e_inflation in ultimate.INFLATIONS:
        phi_u = min(found[0] * phi_inflation, alpha * (1 - ultimate.ROOM_INSET))
        e_needed = ultimate._bisect_smallest(
            lambda e, p=phi_u: ultimate._sampled_worst(scenario, p, e, ("U:e",)) < 0.0, e_room
        )
        if e_needed is None:
            break
        e_u = min(e_needed * e_inflation, e_room)
        last = tuple(
            bound_face(face_model(scenario.law.kind, f), scenario, margin_tol=math.inf)
            for f in ultimate_faces(phi_u, e_u) + attraction_shells(phi_u, e_u)
        )
        if all(r.verdict is Verdict.CERTIFIED for r in last):
            return UltimateSet(Verdict.CERTIFIED, phi_u, e_u, e_u, eps_paper, last)
    return UltimateSet(
        Verdict.UNKNOWN, None, None, None, eps_paper, last, "candidate boxes could not be proved"
    )


def _timeless(u: UltimateSet) -> UltimateSet:
    """``u`` without the wall times of its faces (the one field that differs run to run)."""
    return dataclasses.replace(u, faces=tuple(dataclasses.replace(r, seconds=0.0) for r in u.faces))


@pytest.fixture(scope="module")
def tuned_cell() -> Scenario:
    """The built-in map's worst cell with the gains `tune --map` chooses for it, whose first
    trial fails on an attraction shell and whose second is proved."""
    base = default_map().scenario
    leader = LeaderBounds(base.leader.u_LM, 0.3, base.leader.forward_only)
    return dataclasses.replace(base, leader=leader, gains=Gains(0.9988, 1.9524651472509442))


def test_proved_search_is_the_every_face_search(tuned_cell: Scenario) -> None:
    got = certify_ultimate(tuned_cell)
    assert got.verdict is Verdict.CERTIFIED
    assert _timeless(got) == _timeless(_every_face(tuned_cell))


def test_failed_search_reports_every_face_of_its_last_trial(
    tuned_cell: Scenario, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(ultimate, "INFLATIONS", ultimate.INFLATIONS[:1])
    got = certify_ultimate(tuned_cell)
    assert got.verdict is Verdict.UNKNOWN and len(got.faces) == 8
    assert any(r.verdict is not Verdict.CERTIFIED for r in got.faces)
    assert _timeless(got) == _timeless(_every_face(tuned_cell))
