"""One SOS programme handed to Clarabel's own API (no cvxpy): the fast path of
:func:`viscert.invariance.sos.putinar.solve`.

Columns of x: the free gains (k1, k2), t (mode "best"), then per condition its delta (not
in mode "least_k1", where delta = DELTA_MIN is a constant) and its own block of
:class:`viscert.invariance.sos.conic.Layout` columns. Rows: the coefficient identities
(zero cone; rows no column and no constant touches are dropped), then the bounds
(nonnegative cone: caps, gains >= 0, delta >= t, 1x1 Grams >= GRAM_FLOOR), then one PSD
triangle cone per larger Gram matrix. Two reductions keep the SDP small without changing
what it can certify: copies of a condition (also up to the formation's mirror symmetry,
:mod:`viscert.invariance.sos.symmetry`) are solved once, and a condition with no variable
and nothing free (a side face) is solved in closed form (:func:`_constant`). The answer is
numerical, exactly like the cvxpy path's: only the exact check of
:mod:`viscert.invariance.sos.exact`, run on every condition, makes it a proof.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from viscert.invariance.sos.conic import Layout, coefficients, dense, layout, shape_of, unsvec
from viscert.invariance.sos.identity import ByObject
from viscert.invariance.sos.putinar import (
    DELTA_CAP,
    DELTA_MIN,
    GRAM_FLOOR,
    K1_CAP,
    REGULARISE,
    SOLVER_ATTEMPTS,
    ZERO,
    Condition,
    SDPResult,
    SDPStatus,
    Solution,
    SosMode,
)
from viscert.invariance.sos.symmetry import Flip, distinct, mapped

#: Clarabel's status (its ``str``) -> ours. "AlmostSolved" and anything else are UNKNOWN.
STATUS = {"Solved": SDPStatus.OPTIMAL, "PrimalInfeasible": SDPStatus.INFEASIBLE}


@dataclass(frozen=True)
class _Numbers:
    """A condition's layout and float data, once per condition object (a bisection or a
    sweep over gains solves the same cached conditions again; nothing here mutates them)."""

    layout: Layout
    coefficients: NDArray[np.float64]
    base: NDArray[np.float64]
    p1: NDArray[np.float64]
    p2: NDArray[np.float64]


def _numbers_of(cond: Condition) -> _Numbers:
    shape = shape_of(cond)
    lay = layout(shape)
    arrays = [coefficients(cond, shape)] + [
        dense(p, lay.index) for p in (cond.base, cond.p1, cond.p2)
    ]
    for array in arrays:
        array.flags.writeable = False  # shared by every programme of the condition
    return _Numbers(lay, *arrays)


_numbers: ByObject[_Numbers] = ByObject(_numbers_of)


class _Triplets:
    """COO entries and right-hand sides of one group of rows, appended block by block."""

    def __init__(self) -> None:
        self.rows: list[NDArray[np.int64]] = []
        self.cols: list[NDArray[np.int64]] = []
        self.data: list[NDArray[np.float64]] = []
        self.b: list[NDArray[np.float64]] = []
        self.count = 0

    def add(self, rows: object, cols: object, data: object, b: object) -> None:
        r = np.asarray(rows, dtype=np.int64)
        self.rows.append(r + self.count)
        self.cols.append(np.asarray(cols, dtype=np.int64))
        self.data.append(np.asarray(data, dtype=np.float64))
        rhs = np.atleast_1d(np.asarray(b, dtype=np.float64))
        self.b.append(rhs)
        self.count += len(rhs)

    def arrays(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray]:
        if not self.b:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, np.zeros(0), np.zeros(0)
        return (
            np.concatenate(self.rows),
            np.concatenate(self.cols),
            np.concatenate(self.data),
            np.concatenate(self.b),
        )


@dataclass(frozen=True)
class _Placed:
    """Where one condition lives in x."""

    delta: int | None
    start: int


def _check_mode(mode: str, k1: float | None, k2: float | None) -> None:
    if mode == SosMode.MARGIN:
        return
    if mode == SosMode.LEAST_K1:
        if k1 is not None:
            raise ValueError(f"k1: got {k1!r}, expected None (least_k1 minimises it)")
    elif mode == SosMode.BEST:
        if k1 is not None or k2 is not None:
            raise ValueError(f"k1, k2: got {(k1, k2)!r}, expected None (best chooses them)")
    else:
        raise ValueError(f"mode: got {mode!r}, expected margin, least_k1 or best")


@dataclass
class _Programme:
    """Clarabel's data of one SOS programme, filled condition by condition."""

    mode: str
    k1: float | None
    k2: float | None
    n: int = 0
    k1_col: int | None = None
    k2_col: int | None = None
    t_col: int | None = None
    eq: _Triplets = field(default_factory=_Triplets)
    nonneg: _Triplets = field(default_factory=_Triplets)
    psd: _Triplets = field(default_factory=_Triplets)
    psd_sizes: list[int] = field(default_factory=list)
    q: dict[int, float] = field(default_factory=dict)

    def column(self) -> int:
        self.n += 1
        return self.n - 1

    def gains(self) -> None:
        """The free gains' columns and t's (mode "best"), first in x."""
        self.k1_col = self.column() if self.k1 is None else None
        self.k2_col = self.column() if self.k2 is None else None
        self.t_col = self.column() if self.mode == SosMode.BEST else None

    def add(self, cond: Condition, lay: Layout) -> _Placed:
        """Columns, identity rows, cone rows and objective terms of one condition."""
        delta_col = None if self.mode == SosMode.LEAST_K1 else self.column()
        base = self.n
        self.n += lay.columns
        numbers = _numbers(cond)
        coef = numbers.coefficients
        rows, cols, data = [lay.row], [lay.col + base], [lay.scale * coef[lay.term]]
        rhs = -numbers.base
        for gain, col, vec in (
            (self.k1, self.k1_col, numbers.p1),
            (self.k2, self.k2_col, numbers.p2),
        ):
            if col is None:
                rhs -= float(gain) * vec  # type: ignore[arg-type]
            else:
                nz = np.flatnonzero(vec)
                rows.append(nz)
                cols.append(np.full(len(nz), col))
                data.append(vec[nz])
        one = lay.index[ZERO]
        if delta_col is None:
            rhs[one] -= DELTA_MIN
        else:
            rows.append(np.asarray([one]))
            cols.append(np.asarray([delta_col]))
            data.append(np.ones(1))
            self.nonneg.add([0], [delta_col], [1.0], DELTA_CAP)  # delta <= DELTA_CAP
            if self.t_col is not None:
                self.nonneg.add([0, 0], [self.t_col, delta_col], [1.0, -1.0], 0.0)  # t <= delta
            else:
                self.q[delta_col] = -1.0  # mode margin: maximise every delta
        self.eq.add(np.concatenate(rows), np.concatenate(cols), np.concatenate(data), rhs)
        for size, first in zip(lay.gram_sizes, lay.gram_starts, strict=True):
            width = size * (size + 1) // 2
            floor = np.zeros(width)
            floor[[k * (k + 3) // 2 for k in range(size)]] = -GRAM_FLOOR  # svec(-floor I)
            target = self.nonneg if size == 1 else self.psd
            target.add(np.arange(width), base + first + np.arange(width), -np.ones(width), floor)
            if size > 1:
                self.psd_sizes.append(size)
        for col in lay.diagonal:
            self.q[base + int(col)] = self.q.get(base + int(col), 0.0) + REGULARISE
        return _Placed(delta_col, base)

    def finish(self, k_max: tuple[float, float]) -> None:
        """The gains' bounds and the objective of the mode."""
        for gain_col, cap in ((self.k1_col, k_max[0]), (self.k2_col, k_max[1])):
            if gain_col is None:
                continue
            self.nonneg.add([0], [gain_col], [-1.0], 0.0)  # gain >= 0
            if self.mode == SosMode.BEST or (
                self.mode == SosMode.LEAST_K1 and gain_col == self.k1_col
            ):
                self.nonneg.add([0], [gain_col], [1.0], cap)
        if self.mode == SosMode.LEAST_K1:
            assert self.k1_col is not None  # _check_mode: k1 is free in this mode
            self.q[self.k1_col] = self.q.get(self.k1_col, 0.0) + 1.0
        elif self.mode == SosMode.BEST:
            assert self.t_col is not None
            self.q[self.t_col] = -1.0
        elif self.mode == SosMode.MARGIN:
            pass  # every delta's -1 is in q already
        else:
            raise ValueError(f"mode: got {self.mode!r}, expected margin, least_k1 or best")


def solve_clarabel(
    conditions: list[Condition],
    *,
    k1: float | None,
    k2: float | None,
    mode: str,
    k_max: tuple[float, float] = (K1_CAP, K1_CAP),
) -> SDPResult:
    """The programme of :func:`viscert.invariance.sos.putinar.solve`, built directly."""
    start_time = time.perf_counter()
    _check_mode(mode, k1, k2)
    prog = _Programme(mode, k1, k2)
    prog.gains()
    placed: list[tuple[int, Layout, _Placed]] = []
    unique, copies = distinct(conditions)  # copies, also up to mirror symmetry
    solved: dict[int, Solution] = {}
    for number, cond in enumerate(unique):
        constant = _constant(cond, k1=k1, k2=k2, mode=mode)
        if constant is None:
            lay = _numbers(cond).layout
            placed.append((number, lay, prog.add(cond, lay)))
        elif constant.gram[0, 0] < GRAM_FLOOR:  # nothing free can lift it: no certificate
            seconds = time.perf_counter() - start_time
            return SDPResult(SDPStatus.INFEASIBLE, None, None, (), seconds, _sizes(conditions))
        else:
            solved[number] = constant
    prog.finish(k_max)
    status, x, solver_s = _run(prog)
    if status is not SDPStatus.OPTIMAL:
        seconds = time.perf_counter() - start_time
        return SDPResult(status, None, None, (), seconds, _sizes(conditions), solver_s)
    for number, lay, where in placed:
        solved[number] = _solution(x, where, lay)
    images: dict[tuple[int, Flip], Solution] = {}  # one object per image: exact copies share it
    for cond, (i, flip) in zip(conditions, copies, strict=True):
        if (i, flip) not in images:
            images[i, flip] = mapped(solved[i], cond, flip)
    sols = tuple(images[pair] for pair in copies)
    out_k1 = float(x[prog.k1_col]) if prog.k1_col is not None else k1
    out_k2 = float(x[prog.k2_col]) if prog.k2_col is not None else k2
    seconds = time.perf_counter() - start_time
    return SDPResult(status, out_k1, out_k2, sols, seconds, _sizes(conditions), solver_s)


def _run(prog: _Programme) -> tuple[SDPStatus, NDArray[np.float64], float]:
    """Clarabel on the programme, one SOLVER_ATTEMPTS entry after the other until a clean
    "Solved" or "PrimalInfeasible"; NaN in x fails closed."""
    import clarabel
    import scipy.sparse as sps

    if prog.n == 0:  # every condition was constant and feasible: nothing left to solve
        return SDPStatus.OPTIMAL, np.zeros(0), 0.0
    a_mat, b_vec, cones = _stack(prog, sps, clarabel)
    q_vec = np.zeros(prog.n)
    for col, v in prog.q.items():
        q_vec[col] += v
    p_mat = sps.csc_matrix((prog.n, prog.n))
    status, x, solver_s = SDPStatus.UNKNOWN, np.zeros(prog.n), 0.0
    for options in SOLVER_ATTEMPTS:
        settings = clarabel.DefaultSettings()  # type: ignore[attr-defined]
        settings.verbose = False
        for name, value in options.items():
            setattr(settings, name, value)
        solver = clarabel.DefaultSolver(p_mat, q_vec, a_mat, b_vec, cones, settings)  # type: ignore[attr-defined]
        answer = solver.solve()
        solver_s += float(answer.solve_time)
        status = STATUS.get(str(answer.status), SDPStatus.UNKNOWN)
        x = np.asarray(answer.x, dtype=np.float64)
        if status is SDPStatus.OPTIMAL and not np.all(np.isfinite(x)):
            status = SDPStatus.UNKNOWN  # NaN fails closed
        if status in (SDPStatus.OPTIMAL, SDPStatus.INFEASIBLE):
            break
    return status, x, solver_s


def _sizes(conditions: list[Condition]) -> tuple[int, ...]:
    """Every Gram size, condition by condition (copies included, as the cvxpy path reports)."""
    return tuple(size for cond in conditions for size in _numbers(cond).layout.gram_sizes)


def _constant(cond: Condition, *, k1: float | None, k2: float | None, mode: str) -> Solution | None:
    """The only solution of a condition with no variable and nothing free, else None.

    Such a condition (a side face, a corner's h1 part) reads sigma_0 = q = -T - delta with
    T a number: in mode "least_k1" delta = DELTA_MIN fixes q; in mode "margin" the optimum
    puts q on the floor, delta = min(DELTA_CAP, -T - GRAM_FLOOR). Solving it beside the
    others only slows the SDP, and when q < GRAM_FLOOR the whole programme is infeasible,
    which Clarabel (regularised) reports as "AlmostSolved" after hundreds of iterations.
    """
    if cond.variables or cond.multipliers or cond.equalities or mode == SosMode.BEST:
        return None
    if (k1 is None and cond.p1) or (k2 is None and cond.p2):
        return None
    t = float(cond.base.get(ZERO, 0)) + sum(
        float(gain) * float(p.get(ZERO, 0))
        for gain, p in ((k1, cond.p1), (k2, cond.p2))
        if gain is not None
    )
    if mode == SosMode.LEAST_K1:
        delta = DELTA_MIN
        q = -t - delta
    elif mode == SosMode.MARGIN:
        q = max(GRAM_FLOOR, -t - DELTA_CAP)  # q itself, so that it is never below the floor
        delta = -t - q
    else:
        raise ValueError(f"mode: got {mode!r}, expected margin or least_k1")
    return Solution(gram=np.array([[q]]), multiplier_grams=(), lambdas=(), delta=delta)


def _stack(prog: _Programme, sps: Any, clarabel: Any) -> tuple[Any, NDArray[np.float64], list[Any]]:
    """A, b and the cone list, in Clarabel's row order (zero, nonnegative, PSD)."""
    eq, nonneg, psd, psd_sizes, n = prog.eq, prog.nonneg, prog.psd, prog.psd_sizes, prog.n
    er, ec, ed, eb = eq.arrays()
    touched = np.zeros(len(eb), dtype=bool)
    touched[er[ed != 0]] = True
    keep = touched | (eb != 0)
    renumber = np.cumsum(keep) - 1
    mask = keep[er]
    er, ec, ed, eb = renumber[er[mask]], ec[mask], ed[mask], eb[keep]
    groups = [(er, ec, ed, eb)]
    offset = len(eb)
    cones: list[Any] = [clarabel.ZeroConeT(len(eb))]
    for group, cone in ((nonneg, clarabel.NonnegativeConeT), (psd, None)):
        r, c, d, b = group.arrays()
        groups.append((r + offset, c, d, b))
        offset += len(b)
        if cone is not None and len(b):
            cones.append(cone(len(b)))
    cones += [clarabel.PSDTriangleConeT(size) for size in psd_sizes]
    rows = np.concatenate([g[0] for g in groups])
    cols = np.concatenate([g[1] for g in groups])
    data = np.concatenate([g[2] for g in groups])
    b_vec = np.concatenate([g[3] for g in groups])
    a_mat = sps.csc_matrix((data, (rows, cols)), shape=(len(b_vec), n))
    return a_mat, b_vec, cones


def _solution(x: NDArray[np.float64], placed: _Placed, lay: Layout) -> Solution:
    grams = []
    for size, first in zip(lay.gram_sizes, lay.gram_starts, strict=True):
        width = size * (size + 1) // 2
        grams.append(unsvec(x[placed.start + first : placed.start + first + width], size))
    lambdas = tuple(
        x[placed.start + first : placed.start + first + size].copy()
        for size, first in zip(lay.lambda_sizes, lay.lambda_starts, strict=True)
    )
    delta = DELTA_MIN if placed.delta is None else float(x[placed.delta])
    return Solution(gram=grams[0], multiplier_grams=tuple(grams[1:]), lambdas=lambdas, delta=delta)
