"""Replay a leader manoeuvre with the exact law: the independent check of every witness.

The leader input is piecewise constant (``LeaderSignal``); each piece is integrated by
scipy's DOP853 stepped by hand (as :mod:`viscert.invariance.simulate` does), restarted at
every switch so no step straddles an input jump. Only accepted steps and their dense output
count, and a budget of right-hand-side evaluations and of wall time bounds every replay (the
sgn() switches of (12a) can make the integrator chatter on a sliding surface).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import DOP853
from viscert.models.codegen import FloatArray
from viscert.models.numeric import closed_loop_rhs, constraint_values, scenario_vector
from viscert.models.parameters import Scenario

#: A replay has left K when max_k h_k exceeds this: far above the integration error.
EXIT_MARGIN = 1e-6
RTOL = 1e-9
ATOL = 1e-11
#: Largest step [s]: the law switches sign terms, a long step could jump over a crossing.
MAX_STEP = 0.02
#: Dense-output points checked inside every accepted step.
POINTS_PER_STEP = 4
#: Budgets of one replay.
MAX_EVALUATIONS = 40_000
MAX_SECONDS = 2.0
#: Trajectory samples kept for plots and JSON.
KEPT_POINTS = 200


@dataclass(frozen=True)
class LeaderSignal:
    """u_L, w_L held at ``inputs[i]`` on [times[i], times[i + 1]); ``times[0]`` = 0."""

    times: tuple[float, ...]
    inputs: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        if len(self.times) != len(self.inputs) + 1 or self.times[0] != 0.0:
            raise ValueError("signal: got mismatched times/inputs, expected n + 1 times from 0")
        if any(b <= a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise ValueError("signal: got non-increasing times, expected increasing")

    @property
    def horizon(self) -> float:
        return self.times[-1]

    def admissible(self, scenario: Scenario, *, tol: float = 0.0) -> bool:
        """True when every piece lies in the leader box (to ``tol``)."""
        u_lo, u_hi = scenario.leader.u_L_interval
        w = scenario.leader.w_LM
        return all(
            u_lo - tol <= u <= u_hi + tol and -w - tol <= v <= w + tol for u, v in self.inputs
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "times": list(self.times),
            "u_L": [u for u, _ in self.inputs],
            "w_L": [w for _, w in self.inputs],
        }


def constant_signal(u_L: float, w_L: float, horizon: float) -> LeaderSignal:
    return LeaderSignal((0.0, horizon), ((u_L, w_L),))


@dataclass(frozen=True)
class Replay:
    """What the exact closed loop did under a leader signal."""

    leaves_K: bool
    t_exit: float | None
    max_h: float
    status: str
    t: tuple[float, ...] = field(default=(), repr=False)
    q: tuple[tuple[float, float, float], ...] = field(default=(), repr=False)
    h: tuple[tuple[float, float, float], ...] = field(default=(), repr=False)

    def to_json(self, *, trajectory: bool = False) -> dict[str, Any]:
        out: dict[str, Any] = {
            "leaves_K": self.leaves_K,
            "t_exit": self.t_exit,
            "max_h": self.max_h,
            "status": self.status,
            "exit_margin": EXIT_MARGIN,
            "integrator": f"scipy DOP853, rtol {RTOL:g}, atol {ATOL:g}, max step {MAX_STEP:g} s",
        }
        if trajectory:
            out["trajectory"] = {
                "t": list(self.t),
                "q": [list(v) for v in self.q],
                "h": [list(v) for v in self.h],
            }
        return out


def replay(
    scenario: Scenario,
    q0: tuple[float, float, float],
    signal: LeaderSignal,
    *,
    max_evaluations: int = MAX_EVALUATIONS,
    max_seconds: float = MAX_SECONDS,
) -> Replay:
    """Integrate the exact closed loop from ``q0`` under ``signal``; stop at the first exit.

    ``leaves_K`` is True only when some h_k > EXIT_MARGIN at an accepted step's dense output
    (NaN counts as no exit: a replay that breaks down proves nothing).
    """
    rhs = closed_loop_rhs(scenario.law.kind)
    values = constraint_values()
    params = scenario_vector(scenario)
    start = time.monotonic()
    evaluations = 0

    def h_of(q: FloatArray) -> tuple[float, float, float]:
        with np.errstate(all="ignore"):
            return tuple(float(v) for v in values(q[0], q[1], q[2], *params))  # type: ignore[return-value]

    q = np.array(q0, dtype=np.float64)
    ts, qs, hs = [0.0], [tuple(q)], [h_of(q)]
    max_h = max(hs[0])
    if max_h > EXIT_MARGIN:
        return Replay(True, 0.0, max_h, "started outside K", tuple(ts), tuple(qs), tuple(hs))
    for (t0, t1), (u_L, w_L) in zip(
        zip(signal.times, signal.times[1:], strict=False), signal.inputs, strict=True
    ):

        def rates(_t: float, y: FloatArray, u: float = u_L, w: float = w_L) -> FloatArray:
            with np.errstate(all="ignore"):
                return np.array([float(v) for v in rhs(y[0], y[1], y[2], u, w, *params)])

        solver = DOP853(rates, t0, q, t1, rtol=RTOL, atol=ATOL, max_step=MAX_STEP)
        while solver.status == "running":
            if evaluations + solver.nfev > max_evaluations:
                return _stop(f"stopped after {max_evaluations} evaluations", max_h, ts, qs, hs)
            if time.monotonic() - start > max_seconds:
                return _stop(f"stopped after {max_seconds:g} s of wall time", max_h, ts, qs, hs)
            message = solver.step()
            if solver.status == "failed":
                return _stop(f"integrator: {message}", max_h, ts, qs, hs)
            dense = solver.dense_output()
            assert solver.t_old is not None  # set by the successful step above
            for t in np.linspace(solver.t_old, solver.t, POINTS_PER_STEP + 1)[1:]:
                y = dense(t)
                h = h_of(y)
                if not all(math.isfinite(v) for v in h):
                    return _stop("non-finite state or constraint", max_h, ts, qs, hs)
                max_h = max(max_h, *h)
                ts.append(float(t))
                qs.append(tuple(float(v) for v in y))
                hs.append(h)
                if max(h) > EXIT_MARGIN:
                    return Replay(True, float(t), max_h, "left K", *_thin(ts, qs, hs))
        evaluations += solver.nfev
        q = solver.y.copy()
    return Replay(False, None, max_h, "stayed in K over the horizon", *_thin(ts, qs, hs))


def _thin(ts: list, qs: list, hs: list) -> tuple[tuple, tuple, tuple]:
    """At most KEPT_POINTS samples, always with the first and the last."""
    if len(ts) <= KEPT_POINTS:
        return tuple(ts), tuple(qs), tuple(hs)
    keep = np.unique(np.linspace(0, len(ts) - 1, KEPT_POINTS).astype(int))
    return tuple(ts[i] for i in keep), tuple(qs[i] for i in keep), tuple(hs[i] for i in keep)


def _stop(status: str, max_h: float, ts: list, qs: list, hs: list) -> Replay:
    return Replay(False, None, max_h, status, *_thin(ts, qs, hs))
