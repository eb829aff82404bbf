"""The polynomial identity of one condition as a rational matrix (python-flint ``fmpq_mat``).

The exact check of :mod:`viscert.invariance.sos.exact` compares, coefficient by coefficient,
sigma_0 + sum_i sigma_i g_i + sum_j lambda_j e_j with -T - delta. Every coefficient of the left
side is a *linear* form in the unknowns (the Gram entries, cell by cell, and the lambdas) with
fixed rational weights (the coefficients of g_i and e_j): the identity reads M x = t, with M
depending on the condition only. :func:`identity_of` builds M once per condition, so rounding
and checking a certificate is one exact product in flint's C code (``fmpq_mat``) instead of
thousands of Python ``Fraction`` operations; the arithmetic stays exact (rationals, no float).

The unknowns x, in order: sigma_0's Gram cells row by row (both (a, b) and (b, a): the
projection of :func:`viscert.invariance.sos.exact.round_solution` moves each cell), then every
multiplier Gram likewise, then every lambda. tests/test_sos_identity.py checks M x against the
``Fraction`` products of exact.py on random rational unknowns.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Generic, TypeVar

from flint import fmpq, fmpq_mat, fmpz, fmpz_mat
from viscert.invariance.sos.polynomial import Monomial, Poly
from viscert.invariance.sos.putinar import ZERO, Condition, _mul

#: Values kept at most by each :class:`ByObject` memo (the conditions of a few dozen scenarios).
MAX_MEMO = 4096

T = TypeVar("T")


class ByObject(Generic[T]):
    """A memo of ``fn(obj)`` by the identity of ``obj``, for values derived from immutable
    objects that are not hashable (a Condition holds dicts). The object is kept with its
    value, so its id cannot be reused while the entry lives; at most MAX_MEMO entries."""

    def __init__(self, fn: Callable[[Any], T]) -> None:
        self.fn = fn
        self.found: dict[int, tuple[Any, T]] = {}

    def __call__(self, obj: Any) -> T:
        hit = self.found.get(id(obj))
        if hit is not None and hit[0] is obj:
            return hit[1]
        value = self.fn(obj)
        if len(self.found) >= MAX_MEMO:
            self.found.clear()
        self.found[id(obj)] = (obj, value)
        return value


def fq(x: Fraction | int) -> fmpq:
    """The fmpq of an exact rational."""
    if isinstance(x, int):
        return fmpq(x)
    return fmpq(x.numerator, x.denominator)


@dataclass(frozen=True)
class Identity:
    """M, the monomial of each row, and where each of sigma_0's cells lands."""

    #: Row of every monomial the left side or -T - delta can produce.
    rows: dict[Monomial, int]
    matrix: fmpq_mat
    #: Row of sigma_0's cell (a, b), at index a * n + b.
    gram_rows: tuple[int, ...]
    #: How many of sigma_0's cells land on each row (0: none; a residual there cannot be fixed).
    cells_per_row: tuple[int, ...]
    #: Where each block of x starts: sigma_0, every multiplier Gram, every lambda; then the end.
    starts: tuple[int, ...]
    #: The condition's base, p1 and p2 as columns over :attr:`rows`, and the constant 1.
    base: fmpq_mat
    p1: fmpq_mat
    p2: fmpq_mat
    one: fmpq_mat
    #: (N, D) with M = N / D: M's numerators over one common denominator D > 0.
    integer: tuple[fmpz_mat, fmpz]
    #: The shape of each block of x: (n, n) per Gram matrix (sigma_0 first), (m,) per lambda.
    shapes: tuple[tuple[int, ...], ...]
    #: [base | p1 | p2 | 1]: -T - delta is one product with (1, k1, k2, delta) (:meth:`target`).
    parts: fmpq_mat

    def times_dyadic(self, numerators: list[int], scale: int) -> fmpq_mat:
        """M x for x = numerators / scale, as one integer product (M = N / D, D > 0)."""
        return self.times_integer(fmpz_mat(len(numerators), 1, numerators), scale)

    def times_integer(self, numerators: fmpz_mat, scale: int | fmpz) -> fmpq_mat:
        """M x for the column x = numerators / scale (M = N / D, D > 0; scale > 0)."""
        integer, denominator = self.integer
        return fmpq_mat(integer * numerators) / (denominator * scale)

    def times(self, x: fmpq_mat) -> fmpq_mat:
        """M x, exactly, as one integer product: x = X / d over its common denominator d > 0
        (2.5x faster than the rational product ``matrix * x`` on the front face's)."""
        numerators, denominator = x.numer_denom()
        return self.times_integer(numerators, denominator)

    def target(self, k1: Fraction, k2: Fraction, delta: Fraction) -> fmpq_mat:
        """-T - delta as a column over :attr:`rows` (T = base + k1 p1 + k2 p2)."""
        weights = fmpq_mat(4, 1, [fmpq(1), fq(k1), fq(k2), fq(delta)])
        return -(self.parts * weights)


def _build(cond: Condition) -> Identity:
    rows: dict[Monomial, int] = {}

    def row(m: Monomial) -> int:
        return rows.setdefault(m, len(rows))

    entries: list[tuple[int, int, fmpq]] = []  # (row, column, weight)
    column = 0
    starts = [0]
    n = len(cond.basis)
    gram_rows = []
    for a in range(n):
        for b in range(n):
            r = row(_mul(cond.basis[a], cond.basis[b]))
            gram_rows.append(r)
            entries.append((r, column, fmpq(1)))
            column += 1
    starts.append(column)
    for _, g, basis in cond.multipliers:
        weights = [(m, fq(v)) for m, v in g.items() if v != 0]
        for a in range(len(basis)):
            for b in range(len(basis)):
                ab = _mul(basis[a], basis[b])
                entries += [(row(_mul(ab, m)), column, w) for m, w in weights]
                column += 1
        starts.append(column)
    for _, e, mons in cond.equalities:
        weights = [(m, fq(v)) for m, v in e.items() if v != 0]
        for mon in mons:
            entries += [(row(_mul(mon, m)), column, w) for m, w in weights]
            column += 1
        starts.append(column)
    for p in (cond.base, cond.p1, cond.p2):
        for m in p:
            row(m)
    row(ZERO)
    matrix = fmpq_mat(len(rows), column)
    for r, c, w in entries:
        matrix[r, c] += w
    counts = [0] * len(rows)
    for r in gram_rows:
        counts[r] += 1
    shapes = [(n, n)] + [(len(b), len(b)) for _, _, b in cond.multipliers]
    shapes += [(len(mons),) for _, _, mons in cond.equalities]

    def as_column(p: Poly) -> fmpq_mat:
        out = fmpq_mat(len(rows), 1)
        for m, v in p.items():
            out[rows[m], 0] += fq(v)
        return out

    base, p1, p2, one = (as_column(p) for p in (cond.base, cond.p1, cond.p2, {ZERO: Fraction(1)}))
    part_values = [v for col in (base, p1, p2, one) for v in col.entries()]
    return Identity(
        rows,
        matrix,
        tuple(gram_rows),
        tuple(counts),
        tuple(starts),
        base,
        p1,
        p2,
        one,
        matrix.numer_denom(),
        tuple(shapes),
        fmpq_mat(4, len(rows), part_values).transpose(),
    )


#: The identity of a condition, built once per condition object.
identity_of: ByObject[Identity] = ByObject(_build)


def unknowns(
    gram: Sequence[Sequence[fmpq]],
    multiplier_grams: Sequence[Sequence[Sequence[fmpq]]],
    lambdas: Sequence[Sequence[fmpq]],
) -> fmpq_mat:
    """x: the Gram cells row by row, then every multiplier Gram, then every lambda."""
    flat = [v for r in gram for v in r]
    for q in multiplier_grams:
        flat += [v for r in q for v in r]
    for lam in lambdas:
        flat += list(lam)
    return fmpq_mat(len(flat), 1, flat)


def as_poly(identity: Identity, column: fmpq_mat) -> Poly:
    """A column over :attr:`Identity.rows` as a polynomial of Fractions (zeros dropped)."""
    values = column.entries()
    return {
        m: Fraction(int(values[r].p), int(values[r].q))
        for m, r in identity.rows.items()
        if values[r] != 0
    }
