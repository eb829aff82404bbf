"""Putinar certificates of -hdot - delta >= 0 on each face: one SDP (cvxpy + Clarabel).

For a face with set {g_i >= 0, e_j = 0} and a leader-box vertex (u_L, w_L), the condition is

    -T(x; k1, k2) - delta = sigma_0 + sum_i sigma_i g_i + sum_j lambda_j e_j,

sigma = m^T Q m with Q >= GRAM_FLOOR I (Gram matrices), lambda_j free polynomials and
T = c^m hdot's polynomial upper enclosure (:mod:`viscert.invariance.sos.polynomial`), affine in
(k1, k2).
hdot is affine in (u_L, w_L), so the vertices give the worst case exactly. The floor keeps
every Gram matrix strictly inside the cone, so the rounding of :mod:`viscert.invariance.sos.exact`
keeps
it positive definite. The SDP solution is only numerical: nothing here claims a proof.
"""

from __future__ import annotations

import enum
import itertools
import warnings
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np
from viscert.invariance.sos.polynomial import FacePolynomials, Monomial, PartPolynomial, Poly

if TYPE_CHECKING:  # cvxpy is imported on first solve
    import cvxpy as cp

#: Smallest eigenvalue asked of every Gram matrix (room for the exact rounding).
GRAM_FLOOR = 1e-6
#: Margin delta every condition must reach in the least-k1 program.
DELTA_MIN = 1e-6
#: Caps that keep the margin and gain programs bounded.
DELTA_CAP = 1e3
K1_CAP = 1e4
#: Weight of the trace of every Gram matrix in the objective: the multipliers of the
#: equalities make certificates non-unique, and without it Clarabel drifts along that
#: direction and ends "optimal_inaccurate". It moves the optimum by ~ REGULARISE * trace.
REGULARISE = 1e-7
ZERO: Monomial = (0, 0, 0, 0)


class SosMode(enum.StrEnum):
    """What one SDP optimises (the ``mode`` of :func:`solve` and of ``sos_search``)."""

    #: Maximise each condition's delta at the scenario's fixed gains.
    MARGIN = "margin"
    #: Minimise k1 at a fixed k2, every delta = DELTA_MIN.
    LEAST_K1 = "least_k1"
    #: Maximise the least delta over gains in [0, k_max].
    BEST = "best"


class SDPStatus(enum.Enum):
    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    UNKNOWN = "unknown"


#: Clarabel settings tried in turn until one ends with a clean "optimal" (the default
#: first). The least-k1 programs sit where the interior-point iterates become ill
#: conditioned; a larger static regularisation of the KKT system lets them finish. A
#: setting changes only how the SDP is solved: every answer still goes through the exact
#: check, and no status other than "optimal" is ever used.
SOLVER_ATTEMPTS: tuple[dict[str, float], ...] = (
    {},
    {"static_regularization_constant": 1e-7},
    {"static_regularization_constant": 1e-6},
)
#: cvxpy status -> ours. "optimal_inaccurate" and anything else are UNKNOWN on purpose.
STATUS = {"optimal": SDPStatus.OPTIMAL, "infeasible": SDPStatus.INFEASIBLE}


def monomials(variables: tuple[int, ...], degree: int) -> tuple[Monomial, ...]:
    """All monomials of total degree <= ``degree`` in the listed variables (graded order)."""
    out: list[Monomial] = []
    for total in range(degree + 1):
        for combo in itertools.combinations_with_replacement(variables, total):
            m = [0, 0, 0, 0]
            for v in combo:
                m[v] += 1
            out.append(tuple(m))  # type: ignore[arg-type]
    return tuple(out)


def poly_degree(p: Poly) -> int:
    return max((sum(m) for m, v in p.items() if v != 0), default=0)


@dataclass(frozen=True)
class Condition:
    """One face and vertex: T = base + k1 p1 + k2 p2 (rational, errors included)."""

    face: str
    constraint: str
    vertex: tuple[Fraction, Fraction]
    variables: tuple[int, ...]
    degree: int
    basis: tuple[Monomial, ...]
    #: (label, g_i, basis of sigma_i)
    multipliers: tuple[tuple[str, Poly, tuple[Monomial, ...]], ...]
    #: (label, e_j, monomials of lambda_j)
    equalities: tuple[tuple[str, Poly, tuple[Monomial, ...]], ...]
    base: Poly
    p1: Poly
    p2: Poly


def _weighted(part: PartPolynomial, weight: Fraction) -> Poly:
    """weight * part's sound upper polynomial, error included (|x| <= 1 on the face)."""
    side = part.upper if weight >= 0 else part.lower
    out = {m: weight * v for m, v in side.items()}
    out[ZERO] = out.get(ZERO, Fraction(0)) + abs(weight) * part.error
    return out


def _add(*polys: Poly) -> Poly:
    out: Poly = {}
    for p in polys:
        for m, v in p.items():
            out[m] = out.get(m, Fraction(0)) + v
    return {m: v for m, v in out.items() if v != 0}


def condition(fp: FacePolynomials, vertex: tuple[Fraction, Fraction], degree: int) -> Condition:
    """The SOS condition of face ``fp`` at leader vertex ``vertex`` (gains must be >= 0)."""
    u, w = vertex
    parts = fp.parts
    base = _add(
        _weighted(parts["c0"], Fraction(1)), _weighted(parts["b_u"], u), _weighted(parts["b_w"], w)
    )
    p1 = _add(_weighted(parts["c1"], Fraction(1)))
    p2 = _add(_weighted(parts["c2"], Fraction(1)))
    half = degree // 2
    mults = tuple(
        (label, g, monomials(fp.variables, (degree - poly_degree(g)) // 2))
        for label, g in fp.inequalities
    )
    eqs = tuple(
        (label, e, monomials(fp.variables, degree - poly_degree(e))) for label, e in fp.equalities
    )
    return Condition(
        fp.face,
        fp.constraint,
        vertex,
        fp.variables,
        degree,
        monomials(fp.variables, half),
        mults,
        eqs,
        base,
        p1,
        p2,
    )


@dataclass(frozen=True)
class Solution:
    """The numerical SDP solution of one condition (not a proof)."""

    gram: np.ndarray
    multiplier_grams: tuple[np.ndarray, ...]
    lambdas: tuple[np.ndarray, ...]
    delta: float


@dataclass(frozen=True)
class SDPResult:
    status: SDPStatus
    k1: float | None
    k2: float | None
    solutions: tuple[Solution, ...]
    seconds: float
    #: Gram sizes and monomial rows, for the benchmark.
    sizes: tuple[int, ...]
    #: Clarabel's own time (``seconds`` also counts building the problem in cvxpy).
    solver_seconds: float = 0.0


def _mul(a: Monomial, b: Monomial) -> Monomial:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3])


def solve(
    conditions: list[Condition],
    *,
    k1: float | None,
    k2: float | None,
    mode: str,
    k_max: tuple[float, float] = (K1_CAP, K1_CAP),
) -> SDPResult:
    """One SDP for all conditions. ``mode``: "margin" (maximise each delta at fixed gains),
    "least_k1" (minimise k1 at fixed k2, every delta = DELTA_MIN) or "best" (maximise the
    least delta over gains in [0, k_max])."""
    import time

    import cvxpy as cp
    import scipy.sparse as sps

    start = time.perf_counter()
    cons = []
    k1v = cp.Variable(nonneg=True) if k1 is None else None
    k2v = cp.Variable(nonneg=True) if k2 is None else None
    g1 = k1v if k1v is not None else k1
    g2 = k2v if k2v is not None else k2
    t = cp.Variable() if mode == SosMode.BEST else None
    variables = []
    sizes: list[int] = []
    for cond in conditions:
        rows = monomials(cond.variables, cond.degree)
        index = {m: i for i, m in enumerate(rows)}
        grams, lams, blocks = [], [], []
        for basis, g in [(cond.basis, {ZERO: Fraction(1)})] + [
            (b, g) for _, g, b in cond.multipliers
        ]:
            n = len(basis)
            q = cp.Variable((n, n), symmetric=True)
            cons.append(q - GRAM_FLOOR * np.eye(n) >> 0)
            entries: dict[tuple[int, int], float] = {}
            for a, b in itertools.product(range(n), range(n)):
                for gm, gv in g.items():
                    key = (index[_mul(_mul(basis[a], basis[b]), gm)], a + b * n)
                    entries[key] = entries.get(key, 0.0) + float(gv)
            grams.append(q)
            blocks.append(_sparse(sps, entries, len(rows), n * n) @ cp.vec(q, order="F"))
            sizes.append(n)
        for _, e, mons in cond.equalities:
            lam = cp.Variable(len(mons))
            entries = {}
            for i, m in enumerate(mons):
                for em, ev in e.items():
                    key = (index[_mul(m, em)], i)
                    entries[key] = entries.get(key, 0.0) + float(ev)
            lams.append(lam)
            blocks.append(_sparse(sps, entries, len(rows), len(mons)) @ lam)
        delta = cp.Variable()
        rhs = -(_vec(cond.base, index) + g1 * _vec(cond.p1, index) + g2 * _vec(cond.p2, index))
        rhs = rhs - delta * _vec({ZERO: Fraction(1)}, index)
        cons.append(sum(blocks) == rhs)
        if mode == SosMode.LEAST_K1:
            cons.append(delta == DELTA_MIN)
        elif mode == SosMode.BEST:
            cons.append(delta >= t)
        elif mode == SosMode.MARGIN:
            pass  # delta is free here; the objective maximises it
        else:
            raise ValueError(f"mode: got {mode!r}, expected margin, least_k1 or best")
        cons.append(delta <= DELTA_CAP)
        variables.append((grams, lams, delta))
    reg = REGULARISE * sum(cp.trace(q) for grams, _, _ in variables for q in grams)
    if mode == SosMode.MARGIN:
        objective = cp.Maximize(sum(d for _, _, d in variables) - reg)
    elif mode == SosMode.LEAST_K1:
        if k1v is None:
            raise ValueError(f"k1: got {k1!r}, expected None (least_k1 minimises it)")
        cons.append(k1v <= k_max[0])
        objective = cp.Minimize(k1v + reg)
    elif mode == SosMode.BEST:
        if k1v is None or k2v is None:
            raise ValueError(f"k1, k2: got {(k1, k2)!r}, expected None (best chooses them)")
        assert t is not None  # created above for mode best
        cons += [k1v <= k_max[0], k2v <= k_max[1]]
        objective = cp.Maximize(t - reg)
    else:
        raise ValueError(f"mode: got {mode!r}, expected margin, least_k1 or best")
    problem = cp.Problem(objective, cons)
    status = SDPStatus.UNKNOWN
    for settings in SOLVER_ATTEMPTS:
        try:
            with warnings.catch_warnings():  # an inaccurate attempt is retried, not reported
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=cp.CLARABEL, **settings)
        except cp.SolverError:
            continue
        status = STATUS.get(problem.status, SDPStatus.UNKNOWN)
        if status in (SDPStatus.OPTIMAL, SDPStatus.INFEASIBLE):
            break
    seconds = time.perf_counter() - start
    solver_s = float(getattr(problem.solver_stats, "solve_time", None) or 0.0)
    if status is not SDPStatus.OPTIMAL:
        return SDPResult(status, None, None, (), seconds, tuple(sizes), solver_s)
    sols = tuple(
        Solution(
            gram=np.asarray(grams[0].value, dtype=float),
            multiplier_grams=tuple(np.asarray(q.value, dtype=float) for q in grams[1:]),
            lambdas=tuple(np.asarray(lam.value, dtype=float) for lam in lams),
            delta=_solved(delta),
        )
        for grams, lams, delta in variables
    )
    out_k1 = _solved(k1v) if k1v is not None else k1
    out_k2 = _solved(k2v) if k2v is not None else k2
    return SDPResult(status, out_k1, out_k2, sols, seconds, tuple(sizes), solver_s)


def _solved(variable: cp.Variable) -> float:
    """The value of a scalar cvxpy variable of an optimally solved problem."""
    value = variable.value
    assert value is not None  # set by every solve that returned OPTIMAL
    return float(value)


def _vec(p: Poly, index: dict[Monomial, int]) -> np.ndarray:
    out = np.zeros(len(index))
    for m, v in p.items():
        if m not in index:
            raise ValueError(f"monomial: got {m}, expected degree <= the SOS degree")
        out[index[m]] += float(v)
    return out


def _sparse(sps: object, entries: dict[tuple[int, int], float], rows: int, cols: int) -> object:
    if not entries:
        return sps.csr_matrix((rows, cols))  # type: ignore[attr-defined]
    keys = list(entries)
    data = [entries[k] for k in keys]
    return sps.csr_matrix(  # type: ignore[attr-defined]
        (data, ([k[0] for k in keys], [k[1] for k in keys])), shape=(rows, cols)
    )
