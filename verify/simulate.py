"""Check a counterexample by simulating the closed loop (7) + (12) from it.

The leader input is held constant at the worst vertex v_L of the box found at the
counterexample (the affine split makes it exact there); it is not re-chosen along the way,
so the simulation shows one admissible leader manoeuvre, which is all a refutation needs.
Integration: scipy ``solve_ivp`` (DOP853) with tight tolerances and an event at
h_k = +LEAVE_TOL, so the exit time is located to the integrator's accuracy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from models import symbols as s
from models.codegen import FloatArray, to_numpy
from models.numeric import closed_loop_rhs, scenario_vector
from models.parameters import Scenario
from models.visibility import Constraint, cartesian_constraints
from verify.certificate import Counterexample

#: How far past the boundary (h_k > LEAVE_TOL) counts as having left K: far above the
#: rounding of the start state (~1e-15) and of the integration (RTOL, ATOL).
LEAVE_TOL = 1e-6
#: Default horizon [s]; a violated face with hdot > 0 leaves within ~LEAVE_TOL / hdot.
DEFAULT_HORIZON = 0.5
#: Integrator tolerances: tight, since the exit is judged against LEAVE_TOL.
RTOL = 1e-10
ATOL = 1e-12
#: Largest integration step as a fraction of the horizon (the law has sgn switches).
MAX_STEP_FRACTION = 1e-2
#: Samples of the trajectory at which max h is recorded besides the solver steps.
DENSE_SAMPLES = 201
#: Right-hand-side evaluations before the integration is abandoned (chattering, stiffness).
MAX_EVALUATIONS = 10_000


class _BudgetExceededError(Exception):
    """The integrator used more than MAX_EVALUATIONS right-hand-side evaluations."""


@cache
def constraint_function(name: str) -> Callable[..., tuple[FloatArray, ...]]:
    """h_k (by its certificate name) in Cartesian form as f(x, y, beta, *scenario)."""
    h = cartesian_constraints()[Constraint(name)]
    return to_numpy([h], (*s.CARTESIAN_STATE, *s.SCENARIO))


def simulate_counterexample(
    scenario: Scenario, cex: Counterexample, *, horizon: float = DEFAULT_HORIZON
) -> dict[str, Any]:
    """Simulate from ``cex.q`` under the constant input ``cex.v_L`` for ``horizon`` seconds.

    Returns ``{"leaves_K", "max_h", "t_exit", "horizon", "leader_input", "status"}``:
    ``leaves_K`` is True when the violated constraint h_k exceeds :data:`LEAVE_TOL` within
    the horizon (``t_exit`` is the first such time), otherwise the trajectory only touches
    the boundary (``max_h`` <= LEAVE_TOL) or the integrator failed (``status`` says so).
    """
    rhs = closed_loop_rhs(scenario.law.kind)
    h = constraint_function(cex.constraint)
    params = scenario_vector(scenario)
    u_L, w_L = cex.v_L

    calls = [0]
    visited: list[float] = []

    def rates(_t: float, q: FloatArray) -> FloatArray:
        calls[0] += 1
        if calls[0] > MAX_EVALUATIONS:
            raise _BudgetExceededError
        visited.append(h_k(q))
        with np.errstate(all="ignore"):
            out = rhs(q[0], q[1], q[2], u_L, w_L, *params)
        return np.array([float(v) for v in out])

    def h_k(q: FloatArray) -> float:
        with np.errstate(all="ignore"):
            return float(h(q[0], q[1], q[2], *params)[0])

    def exits(_t: float, q: FloatArray) -> float:
        return h_k(q) - LEAVE_TOL

    exits.terminal = True  # type: ignore[attr-defined]
    exits.direction = 1.0  # type: ignore[attr-defined]

    q0 = np.array(cex.q, dtype=np.float64)
    h_start = h_k(q0)
    if h_start > LEAVE_TOL:  # starts outside already (rounding of q): exit at t = 0
        return _result(True, h_start, 0.0, horizon, cex, "started outside K")
    try:
        solution = solve_ivp(
            rates,
            (0.0, horizon),
            q0,
            method="DOP853",
            rtol=RTOL,
            atol=ATOL,
            max_step=horizon * MAX_STEP_FRACTION,
            events=exits,
            dense_output=True,
        )
    except _BudgetExceededError:
        finite = [v for v in visited if math.isfinite(v)]
        max_h = max(finite, default=math.nan)
        status = f"integrator stopped after {MAX_EVALUATIONS} evaluations"
        return _result(False, max_h, None, horizon, cex, status)
    values = [h_k(q) for q in solution.y.T]
    if solution.sol is not None and solution.t[-1] > 0.0:
        dense = solution.sol(np.linspace(0.0, solution.t[-1], DENSE_SAMPLES))
        values.extend(h_k(q) for q in dense.T)
    finite = [v for v in values if math.isfinite(v)]
    max_h = max(finite) if finite else math.nan
    if solution.t_events[0].size:
        t_exit = float(solution.t_events[0][0])
        return _result(True, max(max_h, LEAVE_TOL), t_exit, horizon, cex, "left K")
    status = "only touches the boundary" if solution.success else f"integrator: {solution.message}"
    return _result(False, max_h, None, horizon, cex, status)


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
