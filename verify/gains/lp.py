"""Small linear programs over the gain plane, built with cvxpy and solved by Clarabel.

A solver status goes through :data:`STATUS`; anything not listed there is UNKNOWN, never
silently treated as optimal or infeasible.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import cast

import numpy as np
from viscert.gains.polygon import FloatArray


class LPStatus(enum.Enum):
    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    UNKNOWN = "unknown"


#: cvxpy status -> ours. "optimal_inaccurate" and the rest are UNKNOWN on purpose.
STATUS = {
    "optimal": LPStatus.OPTIMAL,
    "infeasible": LPStatus.INFEASIBLE,
    "unbounded": LPStatus.UNBOUNDED,
}


@dataclass(frozen=True)
class LPResult:
    status: LPStatus
    x: FloatArray | None
    value: float | None


def solve_lp(
    objective: FloatArray,
    rows: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    *,
    extra_var: bool = False,
    extra_coef: FloatArray | None = None,
) -> LPResult:
    """Minimise objective . z subject to rows[:, :-1] . k (+ extra_coef t) <= rows[:, -1].

    z = k (two gains), or (k, t) with ``extra_var`` (a margin variable t, unbounded), the
    box lo <= k <= hi always applies.
    """
    import cvxpy as cp
    from cvxpy.error import SolverError

    k = cp.Variable(2)
    constraints: list[cp.Constraint] = [k >= lo, k <= hi]
    if extra_var:
        t = cp.Variable()
        lhs = rows[:, :2] @ k + (extra_coef if extra_coef is not None else 0.0) * t
        constraints.append(lhs <= rows[:, 2])
        expr = objective[:2] @ k + objective[2] * t
    else:
        if len(rows):
            constraints.append(rows[:, :2] @ k <= rows[:, 2])
        expr = objective @ k
    problem = cp.Problem(cp.Minimize(expr), constraints)
    try:
        problem.solve(solver=cp.CLARABEL)
    except SolverError:
        return LPResult(LPStatus.UNKNOWN, None, None)
    status = STATUS.get(problem.status, LPStatus.UNKNOWN)
    if status is not LPStatus.OPTIMAL:
        return LPResult(status, None, None)
    assert k.value is not None  # an optimal solve sets every variable's value
    z = np.asarray(k.value, dtype=float)
    if extra_var:
        z = np.append(z, float(cast(float, t.value)))  # a scalar Variable's value: a float
    return LPResult(status, z, float(cast(float, problem.value)))  # optimal: a float
