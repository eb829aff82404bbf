"""Check a counterexample by simulating the closed loop (7) + (12) from it.

The leader input is held constant at the worst vertex v_L of the box found at the
counterexample (the affine split makes it exact there); it is not re-chosen along the way,
so the simulation shows one admissible leader manoeuvre, which is all a refutation needs.
Integration: scipy's DOP853 stepped by hand with tight tolerances, so that only accepted
steps (and their dense output) count as trajectory points and a work budget stops the
chattering the sgn() switches of (12a) can cause on a sliding surface.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
from scipy.integrate import DOP853
from scipy.optimize import brentq
from viscert.invariance.certificate import Counterexample
from viscert.models.codegen import FloatArray
from viscert.models.numeric import closed_loop_rhs, constraint_values, scenario_vector
from viscert.models.parameters import Scenario
from viscert.models.visibility import Constraint

#: How far past the boundary (h_k > LEAVE_TOL) counts as having left K: far above the
#: rounding of the start state (~1e-16) and the integration error (RTOL, ATOL).
LEAVE_TOL = 1e-9
#: Default horizon [s]; a violated face with hdot > 0 leaves within ~LEAVE_TOL / hdot.
DEFAULT_HORIZON = 0.5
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
#: Right-hand-side evaluations before the integration is abandoned (chattering, stiffness).
MAX_EVALUATIONS = 5_000


@cache
def constraint_function(name: str) -> Callable[..., tuple[FloatArray, ...]]:
    """h_k (by its certificate name: h1, h2, h3) as f(x, y, beta, *scenario) -> (h_k,)."""
    index = ("h1", "h2", "h3").index(Constraint(name).value)
    values = constraint_values()
    return lambda *args: (values(*args)[index],)


def simulate_counterexample(
    scenario: Scenario, cex: Counterexample, *, horizon: float = DEFAULT_HORIZON
) -> dict[str, Any]:
    """Simulate from ``cex.q`` under the constant input ``cex.v_L`` for ``horizon`` seconds.

    Returns ``{"leaves_K", "max_h", "t_exit", "horizon", "leader_input", "status"}``:
    ``leaves_K`` is True when the violated constraint h_k exceeds :data:`LEAVE_TOL` on the
    trajectory (``t_exit`` is the first such time, located by root finding on the dense
    output), else it only touches the boundary (``max_h`` <= LEAVE_TOL) or the integration
    stopped early (``status`` says why).
    """
    rhs = closed_loop_rhs(scenario.law.kind)
    h = constraint_function(cex.constraint)
    params = scenario_vector(scenario)
    u_L, w_L = cex.v_L

    def rates(_t: float, q: FloatArray) -> FloatArray:
        with np.errstate(all="ignore"):
            out = rhs(q[0], q[1], q[2], u_L, w_L, *params)
        return np.array([float(v) for v in out])

    def h_k(q: FloatArray) -> float:
        with np.errstate(all="ignore"):
            return float(h(q[0], q[1], q[2], *params)[0])

    q0 = np.array(cex.q, dtype=np.float64)
    max_h = h_start = h_k(q0)
    if h_start > LEAVE_TOL:  # starts outside already (rounding of q): exit at t = 0
        return _result(True, h_start, 0.0, horizon, cex, "started outside K")
    solver = DOP853(
        rates, 0.0, q0, horizon, rtol=RTOL, atol=ATOL, max_step=horizon * MAX_STEP_FRACTION
    )
    status = "only touches the boundary"
    while solver.status == "running":
        if solver.nfev > MAX_EVALUATIONS:
            status = f"integration stopped after {MAX_EVALUATIONS} evaluations (chattering)"
            break
        message = solver.step()
        if solver.status == "failed":
            status = f"integrator: {message}"
            break
        dense = solver.dense_output()
        times = np.linspace(solver.t_old, solver.t, POINTS_PER_STEP + 1)[1:]
        values = [h_k(dense(t)) for t in times]
        finite = [v for v in values if math.isfinite(v)]
        max_h = max([max_h, *finite])
        crossed = [t for t, v in zip(times, values, strict=True) if v > LEAVE_TOL]
        if crossed:
            t_exit = _exit_time(lambda t, d=dense: h_k(d(t)) - LEAVE_TOL, solver.t_old, crossed[0])
            return _result(True, max_h, t_exit, horizon, cex, "left K")
    return _result(False, max_h, None, horizon, cex, status)


def _exit_time(excess: Callable[[float], float], t_old: float, t_new: float) -> float:
    """First time in (t_old, t_new] with excess > 0, by bisection/Brent on the dense output."""
    if excess(t_old) >= 0.0:
        return t_old
    xtol = max((t_new - t_old) * EXIT_XTOL, math.ulp(t_new))
    return float(brentq(excess, t_old, t_new, xtol=xtol, rtol=EXIT_RTOL))


def _result(
    leaves: bool,
    max_h: float,
    t_exit: float | None,
    horizon: float,
    cex: Counterexample,
    status: str,
) -> dict[str, Any]:
    return {
        "leaves_K": leaves,
        "max_h": float(max_h),
        "t_exit": t_exit,
        "horizon": horizon,
        "leader_input": "constant worst vertex " + str(list(cex.v_L)),
        "status": status,
    }
