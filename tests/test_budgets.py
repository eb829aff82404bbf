"""Every replay ends within its work budget and says how (issue 16, issue 10's horizons).

Oracles: the verdict with the replay skipped (the replay never decides a verdict), the
meter's own counts against the budget, the wall clock against the wall budget, and the
closed form phidot = -k2 phi + w_L of the line-of-sight law on the side face (an exit of
hdot = 5.6e-17 cannot pass LEAVE_TOL within the horizon).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time

import pytest
from viscert.invariance import certify as certify_module
from viscert.invariance import simulate as simulate_module
from viscert.invariance.budget import (
    EVALUATIONS_PER_STEP,
    Budget,
    IntegrationStopped,
    Meter,
    Outcome,
)
from viscert.invariance.certificate import Counterexample, Verdict
from viscert.invariance.certify import certify
from viscert.invariance.simulate import LEAVE_TOL, REPLAY_BUDGET, simulate_counterexample
from viscert.models.errors import ParameterError
from viscert.models.parameters import (
    FollowerLaw,
    Formation,
    Gains,
    LawKind,
    LeaderBounds,
    Scenario,
    Sensor,
    default_scenario,
)

#: Wall time a run may take beyond its wall budget: one evaluation and the bookkeeping
#: after the cut (generous: the machine is shared).
WALL_SLACK = 2.0
#: A small budget for the class tests, so that a cut is reached quickly.
SMALL = Budget(max_steps=200, max_seconds=3.0)

#: The scenario of issue 16 (a sweep case whose replay from r = 0 never returned).
ISSUE_16 = Scenario(
    Formation(
        r_0=0.02996415633229441,
        r_d=0.059929692499908954,
        sensor=Sensor(alpha=math.radians(9.0940875266745), L_s=2.6227623020389985),
    ),
    LeaderBounds(0.0012717862649728783, 4.528836251028859, False),
    Gains(1.750297050150168, 26.090814765858077),
    FollowerLaw(LawKind.LOS),  # the law the sweep ran (then the default)
    include_collision=False,
)


def side_point(scenario: Scenario, rho: float, beta: float) -> tuple[float, float, float]:
    """q on the side face phi = +alpha at range rho: atan2(-y, -x) = alpha + beta."""
    a = scenario.formation.sensor.alpha + beta
    return (-rho * math.cos(a), -rho * math.sin(a), beta)


def worst_input(scenario: Scenario) -> tuple[float, float]:
    return (scenario.leader.u_LM, scenario.leader.w_LM)


def timed_replay(
    scenario: Scenario, q: tuple[float, float, float], v_L: tuple[float, float], budget: Budget
) -> tuple[dict, float]:
    cex = Counterexample("side+", "h1", q, v_L, 1.0)
    start = time.monotonic()
    sim = simulate_counterexample(scenario, cex, budget=budget)
    return sim, time.monotonic() - start


def assert_within(sim: dict, seconds: float, budget: Budget) -> None:
    """The replay kept its budget and reports an outcome with a reason."""
    assert Outcome(sim["outcome"]) in Outcome
    assert sim["evaluations"] <= (budget.max_steps + 1) * EVALUATIONS_PER_STEP
    assert seconds <= budget.max_seconds + WALL_SLACK
    assert sim["budget"] == budget.to_json()
    assert sim["status"]
    if sim["outcome"] != Outcome.LEFT_K.value:
        assert sim["leaves_K"] is False and sim["t_exit"] is None


# ----------------------------------------------------------------------- the budget itself
def test_budget_rejects_bad_values() -> None:
    for steps in (0, -1, 1.5, True):
        with pytest.raises(ParameterError, match=r"budget\.max_steps"):
            Budget(max_steps=steps, max_seconds=1.0)  # type: ignore[arg-type]
    for seconds in (0.0, -1.0, math.nan, math.inf, "1"):
        with pytest.raises(ParameterError, match=r"budget\.max_seconds"):
            Budget(max_steps=1, max_seconds=seconds)  # type: ignore[arg-type]


def test_meter_cuts_at_the_step_and_wall_budgets_and_on_nan() -> None:
    meter = Meter(Budget(max_steps=2, max_seconds=100.0))
    for _ in range(3 * EVALUATIONS_PER_STEP - 1):
        meter.evaluation((1.0,))
    with pytest.raises(IntegrationStopped, match="cut short: steps") as stop:
        meter.evaluation((1.0,))
    assert stop.value.outcome is Outcome.CUT_STEPS
    now = [0.0]
    meter = Meter(Budget(max_steps=10**9, max_seconds=1.0), clock=lambda: now[0])
    meter.step()
    now[0] = 1.5
    with pytest.raises(IntegrationStopped, match="cut short: wall time"):
        meter.step()
    with pytest.raises(IntegrationStopped, match="singular"):
        Meter(SMALL).evaluation((0.0, math.nan))


# ------------------------------------------------------------------------- issue 16 itself
def test_issue_16_case_ends_with_the_verdict_it_has_without_the_replay(monkeypatch) -> None:
    """The sweep case that hung: it ends, REFUTED, as with the replay skipped."""
    start = time.monotonic()
    cert = certify(ISSUE_16)
    seconds = time.monotonic() - start
    assert cert.counterexample is not None and cert.counterexample.simulation is not None
    sim = cert.counterexample.simulation
    budget_seconds = certify_module.SIMULATED_CANDIDATES * REPLAY_BUDGET.max_seconds
    assert seconds <= budget_seconds + WALL_SLACK
    assert Outcome(sim["outcome"]) in Outcome

    def skipped(scenario: Scenario, cex: Counterexample) -> dict:
        return {"leaves_K": False, "status": "not simulated"}

    # certify imports the replay on first use, from its module: patch it there
    monkeypatch.setattr(simulate_module, "simulate_counterexample", skipped)
    without = certify(ISSUE_16)
    assert cert.verdict is without.verdict is Verdict.REFUTED
    assert cert.margin == without.margin
    assert [f.verdict for f in cert.faces] == [f.verdict for f in without.faces]


def test_issue_16_replay_from_r_zero_is_singular_at_once() -> None:
    """The side-face point at r = 0 (the law's rates are NaN there) is reported singular."""
    q = side_point(ISSUE_16, 0.0, -0.15872176980501962)
    sim, seconds = timed_replay(ISSUE_16, q, worst_input(ISSUE_16), REPLAY_BUDGET)
    assert_within(sim, seconds, REPLAY_BUDGET)
    assert sim["outcome"] == Outcome.SINGULAR.value and sim["t_end"] == 0.0
    assert "not finite" in sim["status"] and "rests on" in sim["status"]


# ------------------------------------------------------------------------- the class
@pytest.mark.parametrize("rho", [0.0, 1e-300, 1e-12, 1e-9, 1e-6])
@pytest.mark.parametrize("beta", [-0.1587, 0.0, 0.4])
def test_replay_near_r_zero_ends_within_budget(rho: float, beta: float) -> None:
    sim, seconds = timed_replay(ISSUE_16, side_point(ISSUE_16, rho, beta), (0.0, 4.5), SMALL)
    assert_within(sim, seconds, SMALL)


def fixed_scenario() -> Scenario:
    return dataclasses.replace(
        default_scenario(),
        law=FollowerLaw(LawKind.FIXED, math.radians(20.0)),
        include_collision=False,
    )


@pytest.mark.parametrize("eps", [0.0, 1e-12, 1e-9, 1e-6])
@pytest.mark.parametrize("direction", [0.0, 2.0, -2.5])
def test_replay_near_the_fixed_law_field_centre_ends_within_budget(
    eps: float, direction: float
) -> None:
    """F next to r_d_vec = -r_d (cos gamma, sin gamma), on the side face: varphidot ~ 1/|r1|."""
    scenario = fixed_scenario()
    r_d, gamma = scenario.formation.r_d, scenario.law.gamma
    x = -r_d * math.cos(gamma) + eps * math.cos(direction)
    y = -r_d * math.sin(gamma) + eps * math.sin(direction)
    beta = math.atan2(-y, -x) - scenario.formation.sensor.alpha  # phi = +alpha
    sim, seconds = timed_replay(scenario, (x, y, beta), worst_input(scenario), SMALL)
    assert_within(sim, seconds, SMALL)
    if eps == 0.0:  # F(r1) = 0 at the centre: varphi undefined
        assert sim["outcome"] == Outcome.SINGULAR.value


@pytest.mark.parametrize("v_L", [(0.5, 0.3), (0.0, -0.3), (-0.5, 0.0)])
def test_replay_on_the_sliding_surface_ends_within_budget(v_L: tuple[float, float]) -> None:
    """F on |r| = r_d, where sgn(p . r1) of (12a) switches: DOP853 chatters there."""
    scenario = dataclasses.replace(default_scenario(), include_collision=False)
    q = side_point(scenario, scenario.formation.r_d, 0.3)
    sim, seconds = timed_replay(scenario, q, v_L, SMALL)
    assert_within(sim, seconds, SMALL)
    assert sim["outcome"] == Outcome.CUT_STEPS.value  # it does chatter: the budget ends it
    assert "step budget" in sim["status"]


def test_a_replay_cut_by_steps_is_deterministic() -> None:
    """The step budget, not the clock, ends the chattering replay: same input, same JSON
    (it enters the certificate's digest)."""
    scenario = dataclasses.replace(default_scenario(), include_collision=False)
    q = side_point(scenario, scenario.formation.r_d, 0.3)
    first, _ = timed_replay(scenario, q, (0.5, 0.3), SMALL)
    again, _ = timed_replay(scenario, q, (0.5, 0.3), SMALL)
    assert first == again and first["outcome"] == Outcome.CUT_STEPS.value


def test_tiny_wall_budget_cuts_a_regular_replay() -> None:
    scenario = dataclasses.replace(default_scenario(), gains=Gains(3.0, 2.0))
    q = side_point(scenario, 2.0, 0.1)
    budget = Budget(max_steps=10**6, max_seconds=1e-9)
    sim, seconds = timed_replay(scenario, q, worst_input(scenario), budget)
    assert_within(sim, seconds, budget)
    assert sim["outcome"] == Outcome.CUT_WALL.value and "wall-time budget" in sim["status"]


# ----------------------------------------------------------------------- below resolution
def test_exit_below_integrator_resolution_is_said_so(capsys) -> None:
    """Issue 10: k2 = w_LM / alpha to the last digit, hdot = 5.6e-17 on the side face."""
    from viscert.cli.main import main

    code = main(["certify", "--law", "los", "--w-lm", "0.5", "--k2", "0.954929658551372"])
    out = capsys.readouterr().out
    assert code == 1 and "refuted" in out
    assert "does not leave K" not in out
    assert "below what the integrator resolves" in out
    assert (
        main(["certify", "--law", "los", "--w-lm", "0.5", "--k2", "0.954929658551372", "--json"])
        == 1
    )
    cex = json.loads(capsys.readouterr().out)["counterexample"]
    sim = cex["simulation"]
    assert sim["outcome"] == Outcome.COMPLETED.value and sim["leaves_K"] is False
    assert 0.0 <= cex["hdot"] * sim["horizon"] < LEAVE_TOL  # no exit of that size resolvable
    assert sim["max_h"] < LEAVE_TOL
