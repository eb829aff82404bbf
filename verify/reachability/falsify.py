"""The worst leader by optimal control (CasADi, IPOPT), every result replayed exactly.

From a start state q0, the leader input (u_L, w_L) is piecewise constant on N intervals of a
horizon T, inside the leader box (0 <= u_L when the scenario says forward-only). For each
constraint piece (h1 at phi = +alpha, h1 at phi = -alpha, h2, h3) one nonlinear program
maximises that h at the final time: multiple shooting, RK4 on each interval, IPOPT as shipped
with casadi. The law's sgn() and |.| are smoothed (a / sqrt(a^2 + eps^2)) FOR THE SOLVER
ONLY: every optimal signal is then replayed with the exact law by
:func:`viscert.reachability.replay.replay`, and only that replay is reported.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cache
from typing import Any, cast

import casadi as ca
import numpy as np
import sympy as sp
from viscert.models import symbols as s
from viscert.models.closed_loop import cartesian_closed_loop
from viscert.models.codegen import to_casadi
from viscert.models.numeric import scenario_vector
from viscert.models.parameters import LawKind, Scenario
from viscert.reachability.replay import LeaderSignal, Replay, replay

#: Smoothing width of sgn and |.| in the solver's model [same units as their arguments].
SMOOTHING = 1e-2
#: Defaults of the program.
DEFAULT_HORIZON = 3.0
DEFAULT_INTERVALS = 20
RK4_SUBSTEPS = 3
IPOPT_MAX_ITER = 300
IPOPT_MAX_SECONDS = 20.0
#: The smooth pieces of h whose soft maximum over the horizon is maximised.
TARGETS = ("h1+", "h1-", "h2", "h3")
#: Sharpness of the log-sum-exp soft maximum [1 / unit of h].
LSE_SHARPNESS = 200.0
#: Horizons tried, as fractions of the requested one (short first: quick exits).
HORIZON_FRACTIONS = (0.05, 0.3, 1.0)


def _smooth(expr: sp.Expr) -> sp.Expr:
    eps = sp.Float(SMOOTHING)
    expr = cast(  # sympy's stubs type replace() as Basic; replacing in an Expr gives one
        sp.Expr,
        expr.replace(
            lambda e: isinstance(e, sp.sign),
            lambda e: e.args[0] / sp.sqrt(e.args[0] ** 2 + eps**2),
        ),
    )
    return cast(
        sp.Expr,
        expr.replace(lambda e: isinstance(e, sp.Abs), lambda e: sp.sqrt(e.args[0] ** 2 + eps**2)),
    )


@cache
def smooth_rhs(kind: LawKind) -> ca.Function:
    """The closed loop with smoothed signs, f(x, y, beta, u_L, w_L, *scenario) (solver only)."""
    rates = [_smooth(cast(sp.Expr, r)) for r in cartesian_closed_loop(kind).rates]
    return to_casadi(
        f"smooth_{kind.name.lower()}", rates, (*s.CARTESIAN_STATE, *s.LEADER_INPUT, *s.SCENARIO)
    )


@cache
def targets() -> ca.Function:
    """(h1+, h1-, h2, h3) of a state, smooth where K's boundary is (solver only)."""
    rho = sp.sqrt(s.x**2 + s.y**2)
    phi = cast(sp.Expr, s.wrap(sp.atan2(-s.y, -s.x) - s.beta))  # stubs: type[AppliedUndef]
    exprs = [
        phi - s.alpha,
        -phi - s.alpha,
        rho - s.L_s * sp.cos(s.alpha) / sp.cos(phi),
        2 * s.r_0 - rho,
    ]
    return to_casadi("targets", exprs, (*s.CARTESIAN_STATE, *s.SCENARIO))


@dataclass(frozen=True)
class Falsification:
    """The replay-checked worst leader found from ``q0`` (``replay`` is the exact-law run)."""

    q0: tuple[float, float, float]
    target: str
    signal: LeaderSignal
    solver_status: str
    predicted_h: float
    replay: Replay
    seconds: float
    tried: tuple[dict[str, Any], ...]

    def to_json(self) -> dict[str, Any]:
        return {
            "q0": list(self.q0),
            "target": self.target,
            "leader": self.signal.to_json(),
            "solver": {
                "status": self.solver_status,
                "predicted_h": self.predicted_h,
                "smoothing": SMOOTHING,
                "note": "smoothed model, not a proof",
            },
            "exit_time": self.replay.t_exit,
            "max_h": self.replay.max_h,
            "leaves_K": self.replay.leaves_K,
            "replay": self.replay.to_json(trajectory=True),
            "tried": list(self.tried),
        }


@cache
def _step(kind: LawKind, dt: float) -> ca.Function:
    """One RK4_SUBSTEPS-substep RK4 interval of the smoothed loop, and the targets' LSE terms."""
    f = smooth_rhs(kind)
    hs = targets()
    q = ca.SX.sym("q", 3)
    v = ca.SX.sym("v", 2)
    p = ca.SX.sym("p", len(s.SCENARIO))
    args = [p[i] for i in range(len(s.SCENARIO))]

    def rate(y: ca.SX) -> ca.SX:
        return ca.vertcat(*f(y[0], y[1], y[2], v[0], v[1], *args))

    h = dt / RK4_SUBSTEPS
    values = []
    y = q
    for _ in range(RK4_SUBSTEPS):
        k1 = rate(y)
        k2 = rate(y + h / 2 * k1)
        k3 = rate(y + h / 2 * k2)
        k4 = rate(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        values.append(ca.vertcat(*hs(y[0], y[1], y[2], *args)))
    return ca.Function("step", [q, v, p], [y, ca.vertcat(*values)])


def _solve(
    scenario: Scenario, q0: tuple[float, float, float], horizon: float, n: int
) -> tuple[np.ndarray, str, float]:
    """Maximise a soft maximum (log-sum-exp, sharpness LSE_SHARPNESS) of every target h at
    every RK4 substep; the inputs (n x 2), IPOPT's status and the solver's largest h."""
    params = ca.DM(scenario_vector(scenario))
    count = len(TARGETS) if scenario.include_collision else len(TARGETS) - 1
    u_lo, u_hi = scenario.leader.u_L_interval
    w = scenario.leader.w_LM
    step = _step(scenario.law.kind, horizon / n)
    opti = ca.Opti()
    Q = opti.variable(3, n + 1)
    U = opti.variable(2, n)
    terms = []
    opti.subject_to(Q[:, 0] == ca.DM(q0))
    for k in range(n):
        nxt, hs = step(Q[:, k], U[:, k], params)
        opti.subject_to(Q[:, k + 1] == nxt)
        terms += [hs[i] for i in range(hs.shape[0]) if i % len(TARGETS) < count]
        opti.subject_to(opti.bounded(u_lo, U[0, k], u_hi))
        opti.subject_to(opti.bounded(-w, U[1, k], w))
    stacked = ca.vertcat(*terms)
    # Shifted by the start's largest h so that exp() neither underflows nor overflows.
    shift = float(np.max(np.array(targets()(*q0, *scenario_vector(scenario)))[:count]))
    soft_max = shift + ca.log(ca.sum1(ca.exp(LSE_SHARPNESS * (stacked - shift)))) / LSE_SHARPNESS
    opti.minimize(-soft_max)
    opti.set_initial(Q, np.repeat(np.array(q0)[:, None], n + 1, axis=1))
    opti.set_initial(U, np.zeros((2, n)))
    opti.solver(
        "ipopt",
        {"print_time": False, "expand": True},
        {
            "print_level": 0,
            "max_iter": IPOPT_MAX_ITER,
            "max_cpu_time": IPOPT_MAX_SECONDS,
            "sb": "yes",
        },
    )
    try:
        sol = opti.solve()
        status = "solved"
    except RuntimeError:
        sol = opti.debug  # the last iterate is still an admissible guess once clipped
        try:
            status = str(opti.stats().get("return_status", "failed"))
        except RuntimeError:
            status = "failed"
    inputs = np.array(sol.value(U)).reshape(2, n).T
    return inputs, status, float(np.max(sol.value(stacked)))


def falsify(
    scenario: Scenario,
    q0: tuple[float, float, float],
    *,
    horizon: float = DEFAULT_HORIZON,
    intervals: int = DEFAULT_INTERVALS,
) -> Falsification:
    """The worst replayed leader from q0: the earliest replayed exit, else the largest h.

    One program per horizon of HORIZON_FRACTIONS * ``horizon`` (a short horizon resolves a
    quick exit that a long grid would smear); each optimum is clipped to the box and replayed.
    """
    start = time.perf_counter()
    u_lo, u_hi = scenario.leader.u_L_interval
    w = scenario.leader.w_LM
    best: tuple[tuple[float, float], Falsification] | None = None
    tried = []
    for fraction in HORIZON_FRACTIONS:
        span = horizon * fraction
        inputs, status, predicted = _solve(scenario, q0, span, intervals)
        # Clip to the box: IPOPT may end a hair outside it; the replay must be admissible.
        clipped = tuple(
            (float(np.clip(u, u_lo, u_hi)), float(np.clip(v, -w, w))) for u, v in inputs
        )
        signal = LeaderSignal(tuple(span * k / intervals for k in range(intervals + 1)), clipped)
        result = replay(scenario, q0, signal)
        tried.append(
            {
                "horizon": span,
                "solver_status": status,
                "predicted_max_h": predicted,
                "leaves_K": result.leaves_K,
                "t_exit": result.t_exit,
                "max_h": result.max_h,
            }
        )
        key = (0.0, result.t_exit or 0.0) if result.leaves_K else (1.0, -result.max_h)
        candidate = Falsification(
            q0, "soft max of h1, h2, h3", signal, status, predicted, result, 0.0, ()
        )
        if best is None or key < best[0]:
            best = (key, candidate)
        if result.leaves_K:
            break
    if best is None:  # pragma: no cover - HORIZON_FRACTIONS is not empty
        raise ValueError("horizons: got none, expected at least one")
    chosen = best[1]
    return Falsification(
        chosen.q0,
        chosen.target,
        chosen.signal,
        chosen.solver_status,
        chosen.predicted_h,
        chosen.replay,
        time.perf_counter() - start,
        tuple(tried),
    )


def exits_strictly(result: Falsification) -> bool:
    """True when the replay (not the solver) left K by more than its margin."""
    return (
        result.replay.leaves_K
        and result.replay.t_exit is not None
        and math.isfinite(result.replay.max_h)
    )
