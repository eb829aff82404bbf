"""A cheap vectorised search for leader manoeuvres that drive states out of K (not a proof).

Many start states are integrated at once with fixed-step RK4 under each candidate leader
signal (the vertices of the leader box held constant, then bang-bang signals that switch
once). A state whose screened trajectory exceeds SCREEN_EXIT becomes a *candidate*: only the
replay (:mod:`viscert.reachability.replay`) with the exact law and an adaptive integrator can
turn it into a witness.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray
from viscert.models.numeric import closed_loop_rhs, constraint_values, scenario_vector
from viscert.models.parameters import Scenario
from viscert.reachability.replay import LeaderSignal

#: Fixed RK4 step [s] of the screen.
SCREEN_STEP = 5e-3
#: A screened state counts as a candidate once max_k h_k exceeds this [m or rad].
SCREEN_EXIT = 1e-5


def vertex_inputs(scenario: Scenario) -> list[tuple[float, float]]:
    """The vertices of the leader box and the mid values (u_L, w_L)."""
    u_lo, u_hi = scenario.leader.u_L_interval
    w = scenario.leader.w_LM
    us = sorted({u_lo, 0.5 * (u_lo + u_hi), u_hi})
    ws = sorted({-w, 0.0, w})
    return list(itertools.product(us, ws))


def candidate_signals(scenario: Scenario, horizon: float) -> list[LeaderSignal]:
    """Constant vertex inputs, then bang-bang signals switching once at horizon / 4."""
    inputs = vertex_inputs(scenario)
    signals = [LeaderSignal((0.0, horizon), (v,)) for v in inputs]
    corners = [v for v in inputs if v[0] != 0.5 * sum(scenario.leader.u_L_interval)]
    for a, b in itertools.permutations(corners, 2):
        signals.append(LeaderSignal((0.0, 0.25 * horizon, horizon), (a, b)))
    return signals


def screen(
    scenario: Scenario,
    states: NDArray[np.float64],
    signal: LeaderSignal,
    *,
    step: float = SCREEN_STEP,
) -> NDArray[np.float64]:
    """First screened time at which each state (rows x, y, beta) exceeds SCREEN_EXIT; inf if none.

    NaN states (a singular point of the law) stop counting: they are never candidates.
    """
    rhs = closed_loop_rhs(scenario.law.kind)
    values = constraint_values()
    params = scenario_vector(scenario)
    q = np.array(states, dtype=np.float64).T.copy()
    exit_time = np.full(q.shape[1], np.inf)
    alive = np.ones(q.shape[1], dtype=bool)
    t = 0.0
    for (t0, t1), (u, w) in zip(
        zip(signal.times, signal.times[1:], strict=False), signal.inputs, strict=True
    ):
        n = max(1, int(np.ceil((t1 - t0) / step)))
        dt = (t1 - t0) / n

        def f(y: NDArray[np.float64], u: float = u, w: float = w) -> NDArray[np.float64]:
            return np.array(np.broadcast_arrays(*rhs(y[0], y[1], y[2], u, w, *params)))

        for _ in range(n):
            if not alive.any():
                return exit_time
            with np.errstate(all="ignore"):
                y = q[:, alive]
                k1 = f(y)
                k2 = f(y + 0.5 * dt * k1)
                k3 = f(y + 0.5 * dt * k2)
                k4 = f(y + dt * k3)
                q[:, alive] = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
                h = np.max(np.array(np.broadcast_arrays(*values(*q, *params))), axis=0)
            t += dt
            out = alive & (h > SCREEN_EXIT)
            exit_time[out] = t
            alive &= ~out & np.isfinite(h)
    return exit_time
