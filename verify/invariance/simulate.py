"""Check a counterexample by simulating the closed loop (7) + (12) from it.

The leader input is held constant at the worst vertex v_L of the box found at the
counterexample (the affine split makes it exact there); it is not re-chosen along the way,
so the simulation shows one admissible leader manoeuvre, which is all a refutation needs.
Integration: scipy's DOP853 stepped by hand with tight tolerances, so that only accepted
steps (and their dense output) count as trajectory points, under a work :class:`Budget`
(:mod:`viscert.invariance.budget`) charged inside the right-hand side: the sgn() switches of
(12a) can make it chatter on a sliding surface, and near r = 0 or the fixed law's field
centre the rates grow without bound (at r = 0 they are NaN, which once hung scipy's step).

The replay never changes a verdict: a refutation rests on the checked hdot >= 0 at q. What
the replay reports is how it ended (:class:`Outcome`), in ``outcome`` and in words in
``status`` (a verb phrase: "the closed loop <status>").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from typing import Any, cast

import numpy as np
from scipy.integrate import DOP853
from scipy.optimize import brentq
from viscert.invariance.budget import (
    EVALUATIONS_PER_STEP,
    Budget,
    IntegrationStopped,
    Meter,
    Outcome,
)
from viscert.invariance.certificate import Counterexample
from viscert.models.codegen import FloatArray
from viscert.models.footprint import Footprint
from viscert.models.numeric import closed_loop_rhs, constraint_values, scenario_vector
from viscert.models.parameters import Scenario
from viscert.models.visibility import Constraint

#: How far past the boundary (h_k > LEAVE_TOL) counts as having left K: far above the
#: rounding of the start state (~1e-16) and the integration error (RTOL, ATOL).
LEAVE_TOL = 1e-9
#: Default horizon [s]; a violated face with hdot > 0 leaves within ~LEAVE_TOL / hdot.
DEFAULT_HORIZON = 0.5
#: Default work budget of one replay: a regular 0.5 s replay takes ~100-150 steps
#: (max_step = horizon / 100); the wall time is a backstop far above what the steps take.
REPLAY_BUDGET = Budget(max_steps=500, max_seconds=5.0)
#: Integrator tolerances: tight, since the exit is judged against LEAVE_TOL.
RTOL = 1e-10
ATOL = 1e-12
#: Largest integration step as a fraction of the horizon (the law has sgn switches).
MAX_STEP_FRACTION = 1e-2
#: Dense-output points checked inside every accepted step.
POINTS_PER_STEP = 4
#: Accuracy of the exit time, relative to the step it falls in (and to t_exit).
EXIT_XTOL = 1e-9
EXIT_RTOL = 1e-12


@cache
def constraint_function(name: str) -> Callable[..., tuple[FloatArray, ...]]:
    """h_k (by its certificate name: h1, h2, h3) as f(x, y, beta, *scenario) -> (h_k,)."""
    index = ("h1", "h2", "h3").index(Constraint(name).value)
    values = constraint_values()
    return lambda *args: (values(*args)[index],)


@cache
def footprint_constraint(footprint: Footprint, face: str) -> Callable[..., tuple[FloatArray, ...]]:
    """The edge constraint of a footprint face ("edge3", "vertex2:edge3", ...) in metres
    outside the edge's line, as f(x, y, beta, *scenario) -> (g,)."""
    from viscert.models import symbols as s
    from viscert.models.codegen import to_numpy
    from viscert.models.footprint_faces import cartesian_edge

    index = int(face.rsplit(":", 1)[-1].removeprefix("edge"))
    return to_numpy([cartesian_edge(footprint, index)], (*s.CARTESIAN_STATE, *s.SCENARIO))


def simulate_counterexample(
    scenario: Scenario,
    cex: Counterexample,
    *,
    horizon: float = DEFAULT_HORIZON,
    budget: Budget = REPLAY_BUDGET,
) -> dict[str, Any]:
    """Simulate from ``cex.q`` under the constant input ``cex.v_L`` for ``horizon`` seconds.

    Returns ``{"leaves_K", "max_h", "t_exit", "t_end", "horizon", "leader_input", "outcome",
    "status", "steps", "budget"}``: ``leaves_K`` is True when the violated constraint h_k
    exceeds :data:`LEAVE_TOL` on the trajectory (``t_exit`` is the first such time, located
    by root finding on the dense output); ``outcome`` is the :class:`Outcome` value (left K,
    completed, cut short: steps / wall time, singular), ``t_end`` the time reached and
    ``status`` says in words how the replay ended and why.
    """
    rhs = closed_loop_rhs(scenario.law.kind)
    if scenario.footprint is not None and cex.constraint == Constraint.EDGE.value:
        h = footprint_constraint(scenario.footprint, cex.face)
    else:
        h = constraint_function(cex.constraint)
    params = scenario_vector(scenario)
    u_L, w_L = cex.v_L
    meter = Meter(budget)

    def rates(_t: float, q: FloatArray) -> FloatArray:
        with np.errstate(all="ignore"):
            out = [float(v) for v in rhs(q[0], q[1], q[2], u_L, w_L, *params)]
        meter.evaluation(out)
        return np.array(out)

    def h_k(q: FloatArray) -> float:
        with np.errstate(all="ignore"):
            return float(h(q[0], q[1], q[2], *params)[0])

    def result(
        outcome: Outcome, status: str, t_end: float, t_exit: float | None = None
    ) -> dict[str, Any]:
        return _result(outcome, status, max_h, t_end, t_exit, horizon, cex, meter)

    q0 = np.array(cex.q, dtype=np.float64)
    max_h = h_start = h_k(q0)
    if h_start > LEAVE_TOL:  # starts outside already (rounding of q): exit at t = 0
        return result(Outcome.LEFT_K, "started outside K", 0.0, 0.0)
    t_end = 0.0  # the last accepted time
    try:
        rates(0.0, q0)  # a NaN here would make DOP853's first step NaN (and never end)
        solver = DOP853(
            rates, 0.0, q0, horizon, rtol=RTOL, atol=ATOL, max_step=horizon * MAX_STEP_FRACTION
        )
        while solver.status == "running":
            message = solver.step()
            if solver.status == "failed":
                status = f"reached a point the integrator cannot resolve ({message})"
                return result(Outcome.SINGULAR, _at(status, solver.t), solver.t)
            t_end = float(solver.t)
            dense = solver.dense_output()
            assert solver.t_old is not None  # set by the successful step above
            times = np.linspace(solver.t_old, solver.t, POINTS_PER_STEP + 1)[1:]
            values = [h_k(dense(t)) for t in times]
            max_h = max([max_h, *(v for v in values if math.isfinite(v))])
            crossed = [t for t, v in zip(times, values, strict=True) if v > LEAVE_TOL]
            if crossed:
                t_exit = _exit_time(
                    lambda t, d=dense: h_k(d(t)) - LEAVE_TOL, solver.t_old, crossed[0]
                )
                return result(Outcome.LEFT_K, "left K", float(solver.t), t_exit)
    except IntegrationStopped as stop:
        return result(stop.outcome, _stopped(stop, t_end, cex), t_end)
    return result(Outcome.COMPLETED, _stays(cex, max_h, horizon), horizon)


def _at(status: str, t: float) -> str:
    return f"{status} at t = {t:.3g} s"


def _stopped(stop: IntegrationStopped, t_end: float, cex: Counterexample) -> str:
    """Why a replay was cut short, and that the refutation does not rest on it."""
    if stop.outcome is Outcome.SINGULAR:
        what = _at(f"reached a singular point of the law ({stop.reason})", t_end)
    else:
        what = _at(f"was cut short ({stop.reason})", t_end)
    return (
        f"{what} before h_k passed LEAVE_TOL = {LEAVE_TOL:g}; the refutation rests on"
        f" hdot = {cex.hdot:.3g} >= 0 at q, not on the replay"
    )


def _stays(cex: Counterexample, max_h: float, horizon: float) -> str:
    """Why a replay that ran its horizon did not show an exit."""
    if cex.hdot * horizon > LEAVE_TOL:
        return f"only touches the boundary (max h_k = {max_h:.3g} <= LEAVE_TOL = {LEAVE_TOL:g})"
    needed = f"~{LEAVE_TOL / cex.hdot:.3g} s" if cex.hdot > 0.0 else "forever"
    return (
        f"only touches the boundary to the integrator's accuracy: the exit at hdot ="
        f" {cex.hdot:.3g} is below what the integrator resolves (h_k would pass LEAVE_TOL ="
        f" {LEAVE_TOL:g} after {needed}, the replay runs {horizon:g} s at rtol {RTOL:g});"
        " the refutation rests on hdot >= 0 at q"
    )


def _exit_time(excess: Callable[[float], float], t_old: float, t_new: float) -> float:
    """First time in (t_old, t_new] with excess > 0, by bisection/Brent on the dense output."""
    if excess(t_old) >= 0.0:
        return t_old
    xtol = max((t_new - t_old) * EXIT_XTOL, math.ulp(t_new))
    # scipy is untyped: pyright infers rtol: float64 from its default and a tuple return
    # (full_output); with full_output=False brentq returns the root as a float
    root = cast(Callable[..., float], brentq)
    return float(root(excess, t_old, t_new, xtol=xtol, rtol=EXIT_RTOL))


def _result(
    outcome: Outcome,
    status: str,
    max_h: float,
    t_end: float,
    t_exit: float | None,
    horizon: float,
    cex: Counterexample,
    meter: Meter,
) -> dict[str, Any]:
    """The replay's JSON (deterministic: steps, not seconds, unless the wall budget cut it)."""
    return {
        "leaves_K": outcome is Outcome.LEFT_K,
        "max_h": float(max_h),
        "t_exit": t_exit,
        "t_end": float(t_end),
        "horizon": horizon,
        "leader_input": "constant worst vertex " + str(list(cex.v_L)),
        "outcome": outcome.value,
        "status": status,
        "steps": meter.evaluations // EVALUATIONS_PER_STEP,
        "evaluations": meter.evaluations,
        "budget": meter.budget.to_json(),
    }
