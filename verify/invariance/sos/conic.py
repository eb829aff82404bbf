"""The SOS programme of :mod:`viscert.invariance.sos.putinar` as Clarabel's own conic data.

Clarabel solves  min q^T x  s.t.  A x + s = b,  s in K  (K: zero, nonnegative and PSD
triangle cones, in row order). This module writes the same programme as
:func:`viscert.invariance.sos.putinar.solve` -- the same variables, constraints,
floor, caps and regulariser -- straight into (q, A, b, K), skipping cvxpy's
canonicalisation (~90 % of that path's time).

Every Gram matrix Q is a column block holding svec(Q), Clarabel's scaled upper triangle
(column by column, off-diagonal entries times sqrt 2, so <svec X, svec Y> = <X, Y>). Its
cone rows are s = svec(Q) - GRAM_FLOOR svec(I), i.e. Q - GRAM_FLOOR I >= 0 (1x1 blocks
go to the nonnegative cone). In the coefficient identity an off-diagonal Q_ab occurs twice
(a b and b a), so its column enters with weight 2 / sqrt 2 = sqrt 2.

The coefficient-matching pattern depends only on a condition's *shape* (variables, degree,
supports of the g_i and e_j): :func:`layout` builds it once per shape and per process as
index arrays; per condition only the numbers are gathered. A bisection or a gain sweep
re-solving the same faces pays the pattern once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

import numpy as np
from numpy.typing import NDArray
from viscert.invariance.sos.polynomial import Monomial, Poly
from viscert.invariance.sos.putinar import Condition, _mul, monomials

SQRT2 = math.sqrt(2.0)
#: The constant monomial (sigma_0 is multiplied by g = 1).
ONE: Poly = {(0, 0, 0, 0): 1}  # type: ignore[dict-item]


@dataclass(frozen=True)
class Shape:
    """What a condition's coefficient pattern depends on (hashable: the cache key)."""

    variables: tuple[int, ...]
    degree: int
    #: basis of sigma_0, then (basis, support of g_i) of each sigma_i
    grams: tuple[tuple[tuple[Monomial, ...], tuple[Monomial, ...]], ...]
    #: (monomials of lambda_j, support of e_j)
    equalities: tuple[tuple[tuple[Monomial, ...], tuple[Monomial, ...]], ...]


def shape_of(cond: Condition) -> Shape:
    sigmas = tuple(
        (b, tuple(sorted(m for m, v in g.items() if v != 0))) for _, g, b in cond.multipliers
    )
    grams = ((cond.basis, ((0, 0, 0, 0),)), *sigmas)
    eqs = tuple(
        (mons, tuple(sorted(m for m, v in e.items() if v != 0))) for _, e, mons in cond.equalities
    )
    return Shape(cond.variables, cond.degree, grams, eqs)


def coefficients(cond: Condition, shape: Shape) -> NDArray[np.float64]:
    """The numbers :class:`Layout` gathers from: 1 (sigma_0), each g_i's, each e_j's."""
    values = [1.0]
    for (_, g, _), (_, support) in zip(cond.multipliers, shape.grams[1:], strict=True):
        values += [float(g[m]) for m in support]
    for (_, e, _), (_, support) in zip(cond.equalities, shape.equalities, strict=True):
        values += [float(e[m]) for m in support]
    return np.asarray(values, dtype=np.float64)


@dataclass(frozen=True)
class Layout:
    """One shape's columns and coefficient-matching pattern.

    Entry k of the condition's identity block is ``scale[k] * coefficients[term[k]]`` at
    (``row[k]``, ``col[k]``); columns are the condition's own (svec blocks, then lambdas).
    """

    rows: tuple[Monomial, ...]
    index: dict[Monomial, int] = field(compare=False)
    gram_sizes: tuple[int, ...]
    #: first column of each Gram block, then of each lambda block
    gram_starts: tuple[int, ...]
    lambda_starts: tuple[int, ...]
    lambda_sizes: tuple[int, ...]
    columns: int
    row: NDArray[np.int64] = field(compare=False)
    col: NDArray[np.int64] = field(compare=False)
    term: NDArray[np.int64] = field(compare=False)
    scale: NDArray[np.float64] = field(compare=False)
    #: columns of the Gram diagonals (trace, floor)
    diagonal: NDArray[np.int64] = field(compare=False)


def svec_pairs(n: int) -> list[tuple[int, int]]:
    """Clarabel's PSDTriangleConeT order: upper triangle, column by column."""
    return [(i, j) for j in range(n) for i in range(j + 1)]


@cache
def layout(shape: Shape) -> Layout:
    """The pattern of ``shape`` (built once per shape and process)."""
    rows = monomials(shape.variables, shape.degree)
    index = {m: i for i, m in enumerate(rows)}
    row: list[int] = []
    col: list[int] = []
    term: list[int] = []
    scale: list[float] = []
    diagonal: list[int] = []
    sizes, starts = [], []
    start, first_term = 0, 0
    for basis, support in shape.grams:
        n = len(basis)
        sizes.append(n)
        starts.append(start)
        for k, (a, b) in enumerate(svec_pairs(n)):
            if a == b:
                diagonal.append(start + k)
            ab = _mul(basis[a], basis[b])
            for t, gm in enumerate(support):
                row.append(_row(index, _mul(ab, gm)))
                col.append(start + k)
                term.append(first_term + t)
                scale.append(1.0 if a == b else SQRT2)
        start += n * (n + 1) // 2
        first_term += len(support)
    lam_starts, lam_sizes = [], []
    for mons, support in shape.equalities:
        lam_starts.append(start)
        lam_sizes.append(len(mons))
        for i, m in enumerate(mons):
            for t, em in enumerate(support):
                row.append(_row(index, _mul(m, em)))
                col.append(start + i)
                term.append(first_term + t)
                scale.append(1.0)
        start += len(mons)
        first_term += len(support)
    return Layout(
        rows=rows,
        index=index,
        gram_sizes=tuple(sizes),
        gram_starts=tuple(starts),
        lambda_starts=tuple(lam_starts),
        lambda_sizes=tuple(lam_sizes),
        columns=start,
        row=np.asarray(row, dtype=np.int64),
        col=np.asarray(col, dtype=np.int64),
        term=np.asarray(term, dtype=np.int64),
        scale=np.asarray(scale, dtype=np.float64),
        diagonal=np.asarray(diagonal, dtype=np.int64),
    )


def _row(index: dict[Monomial, int], m: Monomial) -> int:
    if m not in index:
        raise ValueError(f"monomial: got {m}, expected degree <= the SOS degree")
    return index[m]


def dense(p: Poly, index: dict[Monomial, int]) -> NDArray[np.float64]:
    """The coefficient vector of ``p`` over the rows ``index``."""
    out = np.zeros(len(index))
    for m, v in p.items():
        out[_row(index, m)] += float(v)
    return out


@cache
def _triangle(n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    pairs = svec_pairs(n)
    return (
        np.asarray([a for a, _ in pairs], dtype=np.int64),
        np.asarray([b for _, b in pairs], dtype=np.int64),
    )


def unsvec(v: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """The symmetric matrix of a scaled upper triangle (inverse of Clarabel's svec)."""
    a, b = _triangle(n)
    vals = np.where(a == b, v, v / SQRT2)
    q = np.zeros((n, n))
    q[a, b] = vals
    q[b, a] = vals
    return q
