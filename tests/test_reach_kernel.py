"""Soundness of ``reach``: inner states stay, witnesses leave, a certified K is all inner."""

from __future__ import annotations

import dataclasses
import math
import time
import types

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_reach_family import formation_k15
from viscert.models.numeric import (
    closed_loop_rhs,
    constraint_values,
    polar_to_cartesian,
    scenario_vector,
)
from viscert.models.parameters import FollowerLaw, LawKind, default_scenario
from viscert.reachability import kernel as kernel_module
from viscert.reachability.falsify import falsify
from viscert.reachability.kernel import (
    find_witness,
    inner_estimate,
    outer_estimate,
    reach_verdict,
    sample_k,
)
from viscert.reachability.replay import EXIT_MARGIN, LeaderSignal
from viscert.reachability.screen import SCREEN_EXIT, candidate_signals, screen

#: Inner start states tried against the dense set of bang-bang leaders.
INNER_STATES = 300
#: Horizon [s] of those leaders, and the number of random multi-switch signals.
BANG_HORIZON = 4.0
RANDOM_SIGNALS = 12
SWITCHES = 6


@pytest.fixture(scope="session")
def k15_inner(shared_result):
    """The k1 = 1.5 formation and its inner estimate, computed once per run for every worker
    (a session fixture, so that this file's slow tests spread over the workers)."""
    scenario = formation_k15()
    return scenario, shared_result(
        f"inner_estimate({scenario!r})", lambda: inner_estimate(scenario)
    )


def test_certified_formation_kernel_is_all_of_k() -> None:
    scenario = default_scenario()
    inner = inner_estimate(scenario)
    assert inner.invariant and inner.fraction == 1.0 and reach_verdict(inner) == "invariant"
    states = sample_k(scenario, 50, seed=2)
    from viscert.models.numeric import cartesian_to_polar

    rho, _, phi = cartesian_to_polar()(*states.T)
    assert all(inner.contains(float(r), float(p)) for r, p in zip(rho, phi, strict=True))


def test_k15_inner_fraction_and_gap(k15_inner) -> None:
    """The issue's target: the gap between inner and outer is at most 5 % of K."""
    scenario, inner = k15_inner
    assert reach_verdict(inner) == "partial"
    assert 0.95 <= inner.fraction < 1.0
    outer = outer_estimate(scenario, inner, samples=60, seed=1, budget=10.0)
    assert 1.0 - inner.fraction - outer.fraction <= 0.05


def _random_bang_bang(scenario, rng) -> list[LeaderSignal]:
    u_lo, u_hi = scenario.leader.u_L_interval
    w = scenario.leader.w_LM
    out = []
    for _ in range(RANDOM_SIGNALS):
        times = np.sort(rng.uniform(0, BANG_HORIZON, SWITCHES))
        inputs = tuple(
            (float(rng.choice([u_lo, u_hi])), float(rng.choice([-w, w])))
            for _ in range(SWITCHES + 1)
        )
        out.append(LeaderSignal((0.0, *map(float, times), BANG_HORIZON), inputs))
    return out


def test_no_inner_state_is_driven_out_by_bang_bang_leaders(k15_inner) -> None:
    """Dense check of soundness: states from the inner boxes (biased to the outermost box of
    each cell, where an unsound cap would show) never leave K under bang-bang leaders."""
    scenario, inner = k15_inner
    rng = np.random.default_rng(7)
    boxes = inner.boxes
    picks = rng.integers(0, len(boxes), INNER_STATES)
    rows = []
    for i in picks:
        b = boxes[i]
        rho = b.rho_hi - rng.uniform(0, 0.02) * (b.rho_hi - b.rho_lo)
        phi = rng.uniform(b.phi_lo, b.phi_hi)
        rows.append(polar_to_cartesian(rho, rng.uniform(-math.pi, math.pi), phi))
    states = np.array(rows, dtype=float)
    signals = candidate_signals(scenario, BANG_HORIZON) + _random_bang_bang(scenario, rng)
    for signal in signals:
        exit_times = screen(scenario, states, signal)
        assert np.all(np.isinf(exit_times)), signal


def test_no_inner_state_is_driven_out_by_the_falsifier(k15_inner) -> None:
    scenario, inner = k15_inner
    box = max(inner.boxes, key=lambda b: b.phi_hi)  # the outermost cell: the front corner
    x, y, beta = polar_to_cartesian(box.rho_hi, 0.3, box.phi_hi)
    q0 = (float(x), float(y), float(beta))
    result = falsify(scenario, q0, horizon=1.0, intervals=10)
    assert not result.replay.leaves_K
    assert result.replay.max_h <= 0.0


def _independent_max_h(scenario, q0, signal: LeaderSignal) -> float:
    """Largest h along an RK45 run (another integrator than the replay's DOP853)."""
    rhs = closed_loop_rhs(scenario.law.kind)
    params = scenario_vector(scenario)
    q = np.array(q0, dtype=float)
    worst = -math.inf
    for (t0, t1), (u, w) in zip(
        zip(signal.times, signal.times[1:], strict=False), signal.inputs, strict=True
    ):
        sol = solve_ivp(
            lambda _t, y, u=u, w=w: [float(v) for v in rhs(*y, u, w, *params)],
            (t0, t1),
            q,
            method="RK45",
            rtol=1e-10,
            atol=1e-12,
            max_step=1e-3,
            dense_output=True,
        )
        ts = np.linspace(t0, t1, 200)
        hs = np.max(np.array(constraint_values()(*sol.sol(ts), *params)), axis=0)
        worst = max(worst, float(np.max(hs)))
        q = sol.y[:, -1]
    return worst


def test_falsifier_exit_is_confirmed_by_an_independent_integrator() -> None:
    scenario = dataclasses.replace(default_scenario(), law=FollowerLaw(LawKind.FIXED))
    x, y, beta = polar_to_cartesian(2.0, 0.4, 0.2)
    q0 = (float(x), float(y), float(beta))
    result = falsify(scenario, q0, horizon=2.0, intervals=10)
    assert result.replay.leaves_K and result.replay.t_exit is not None
    assert result.signal.admissible(scenario)
    assert _independent_max_h(scenario, q0, result.signal) > EXIT_MARGIN


def test_fixed_law_outer_estimate_covers_k() -> None:
    """The fixed law: no certified member, and nearly every sampled state is witnessed out."""
    scenario = dataclasses.replace(default_scenario(), law=FollowerLaw(LawKind.FIXED))
    inner = inner_estimate(scenario)
    assert reach_verdict(inner) == "empty"
    # No wall-clock budget: the search runs through every candidate signal, so the answer
    # does not depend on how loaded the machine is.
    outer = outer_estimate(scenario, inner, samples=40, seed=3, budget=math.inf)
    assert outer.fraction >= 0.95
    for witness in outer.witnesses[:5]:
        assert witness.replay.leaves_K and witness.signal.admissible(scenario)
        assert _independent_max_h(scenario, witness.q0, witness.signal) > EXIT_MARGIN


#: The k1 = 1.5 sliver at the front corners, as depths [m] normal to the front face at
#: |phi| = alpha - CORNER_OFFSET: a witness at WITNESS_DEPTH, a proof at PROVED_DEPTH.
#: The issue's "about 0.01 m" is the sliver's size: the worst constant leader (shown optimal
#: there in the note of issue 12) drives out states up to ~8.4 mm deep, none at 8.5 mm, and
#: the chamfered member proves 9.9 mm; the truth lies between the two bounds.
CORNER_OFFSET = 1e-4
WITNESS_DEPTH = 8e-3
PROVED_DEPTH = 1.05e-2
#: F's bearing from L at which the corner states are tried (the worst one: cos theta = -1).
WORST_THETA = math.pi - 0.017


def _corner_state(scenario, depth: float, theta: float = WORST_THETA) -> np.ndarray:
    D, alpha = scenario.sensor.front_distance, scenario.sensor.alpha
    phi = alpha - CORNER_OFFSET
    return np.array(polar_to_cartesian((D - depth) / math.cos(phi), theta, phi), dtype=float)


def test_k15_front_corner_sliver_is_outside_and_deep_states_inside(k15_inner) -> None:
    scenario, inner = k15_inner
    corner = _corner_state(scenario, WITNESS_DEPTH)
    witness = find_witness(scenario, np.array([corner]), budget=math.inf)[0]  # no clock
    assert witness is not None and witness.replay.leaves_K
    assert _independent_max_h(scenario, witness.q0, witness.signal) > EXIT_MARGIN
    D, alpha = scenario.sensor.front_distance, scenario.sensor.alpha
    phi = alpha - CORNER_OFFSET
    assert not inner.contains((D - WITNESS_DEPTH) / math.cos(phi), phi)
    assert inner.contains((D - PROVED_DEPTH) / math.cos(phi), phi)
    assert inner.contains(scenario.formation.r_d, 0.0)
    assert inner.contains(0.9 * D, 0.5 * alpha)
    assert SCREEN_EXIT > EXIT_MARGIN


def test_k15_proved_corner_states_are_never_driven_out(k15_inner) -> None:
    """Tries to break the chamfer: states PROVED_DEPTH inside the corner, over a dense set
    of bearings theta and both corners, under every screened leader signal."""
    scenario, inner = k15_inner
    D, alpha = scenario.sensor.front_distance, scenario.sensor.alpha
    rows = []
    for sign in (+1.0, -1.0):
        for theta in np.linspace(-math.pi, math.pi, 121):
            for offset in (CORNER_OFFSET, 5e-3, 2e-2):
                phi = sign * (alpha - offset)
                rho = (D - PROVED_DEPTH) / math.cos(phi)
                assert inner.contains(rho, phi)
                rows.append(polar_to_cartesian(rho, float(theta), phi))
    states = np.array(rows, dtype=float)
    for signal in candidate_signals(scenario, 1.0):
        assert np.all(np.isinf(screen(scenario, states, signal))), signal


def test_the_witness_search_does_not_read_the_clock_and_stops_at_its_replay_count(
    monkeypatch, k15_inner
) -> None:
    """The same answer on a machine whose clock races (a busy CI box), and a search capped at
    its replay count leaves the states it did not reach undecided (None), never wrong."""
    scenario, _ = k15_inner
    corner = _corner_state(scenario, WITNESS_DEPTH)
    states = np.array([corner, corner])
    calm = find_witness(scenario, states)
    clock = [0.0]

    def racing() -> float:
        clock[0] += 1000.0
        return clock[0]

    # The kernel's own clock only (the replay keeps its wall-time safety budget).
    fake_time = types.SimpleNamespace(monotonic=racing, perf_counter=time.perf_counter)
    monkeypatch.setattr(kernel_module, "time", fake_time)
    raced = find_witness(scenario, states)
    assert [w is not None for w in raced] == [w is not None for w in calm] == [True, True]
    assert [w.signal for w in raced if w] == [w.signal for w in calm if w]
    capped = find_witness(scenario, states, max_replays=1)  # one replay: one witness at most
    assert sum(w is not None for w in capped) <= 1
    assert all(w.replay.leaves_K for w in capped if w is not None)
    assert find_witness(scenario, states, max_replays=0) == [None, None]
