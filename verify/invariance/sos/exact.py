"""Rounding of an SDP solution to rationals and its exact check (python-flint fmpq).

A numerical Gram matrix is not a proof. :func:`round_solution` rounds the multipliers
sigma_i (i >= 1) and lambda_j to dyadic rationals, then *projects* the rounded sigma_0 Gram
matrix onto the affine set where the polynomial identity holds exactly (Peyrl-Parrilo: for
a monomial basis the coefficient constraints have disjoint supports, so the projection is
"spread each coefficient's residual evenly over the entries that produce it").
:func:`check` then verifies, in exact rational arithmetic, the identity
-T - delta = sigma_0 + sum sigma_i g_i + sum lambda_j e_j coefficient by coefficient, and
that every Gram matrix is positive definite (exact LDL^T, all pivots > 0). Only a passed
check may become CERTIFIED.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from fractions import Fraction

import numpy as np
from flint import fmpq
from viscert.invariance.sos.polynomial import Monomial, Poly
from viscert.invariance.sos.putinar import ZERO, Condition, Solution, _mul

#: Multipliers are rounded to multiples of 2**-ROUND_BITS before the projection.
ROUND_BITS = 40
ARITHMETIC = "exact rational check (python-flint fmpq) of a rounded SDP solution"
NUMERICAL = "numerical SDP solution (Clarabel, float64; not a proof)"

Matrix = tuple[tuple[Fraction, ...], ...]


@dataclass(frozen=True)
class ExactCertificate:
    """The rational data of one condition's certificate: enough to re-check it alone."""

    condition: Condition
    k1: Fraction
    k2: Fraction
    delta: Fraction
    gram: Matrix
    multiplier_grams: tuple[Matrix, ...]
    lambdas: tuple[tuple[Fraction, ...], ...]

    def target(self) -> Poly:
        """-T - delta, the polynomial the multipliers must reproduce."""
        c = self.condition
        out: Poly = {}
        for p, w in ((c.base, Fraction(1)), (c.p1, self.k1), (c.p2, self.k2)):
            for m, v in p.items():
                out[m] = out.get(m, Fraction(0)) - w * v
        out[ZERO] = out.get(ZERO, Fraction(0)) - self.delta
        return {m: v for m, v in out.items() if v != 0}


def to_rational(x: float, bits: int = ROUND_BITS) -> Fraction:
    return Fraction(round(float(x) * 2**bits), 2**bits)


def _round_matrix(q: np.ndarray) -> Matrix:
    sym = (q + q.T) / 2
    return tuple(tuple(to_rational(v) for v in row) for row in sym)


def gram_poly(basis: tuple[Monomial, ...], q: Matrix, times: Poly | None = None) -> Poly:
    """(m^T Q m) * times, exactly."""
    out: Poly = {}
    times = times or {ZERO: Fraction(1)}
    for a, b in itertools.product(range(len(basis)), repeat=2):
        if q[a][b] == 0:
            continue
        ab = _mul(basis[a], basis[b])
        for gm, gv in times.items():
            key = _mul(ab, gm)
            out[key] = out.get(key, Fraction(0)) + q[a][b] * gv
    return out


def _free_poly(mons: tuple[Monomial, ...], coefs: tuple[Fraction, ...], e: Poly) -> Poly:
    out: Poly = {}
    for m, v in zip(mons, coefs, strict=True):
        for em, ev in e.items():
            key = _mul(m, em)
            out[key] = out.get(key, Fraction(0)) + v * ev
    return out


def multiplier_sum(cert: ExactCertificate) -> Poly:
    """sum_i sigma_i g_i + sum_j lambda_j e_j (i >= 1), exactly."""
    c = cert.condition
    out: Poly = {}
    pieces = [
        gram_poly(b, q, g)
        for (_, g, b), q in zip(c.multipliers, cert.multiplier_grams, strict=True)
    ]
    pieces += [
        _free_poly(mons, lam, e)
        for (_, e, mons), lam in zip(c.equalities, cert.lambdas, strict=True)
    ]
    for p in pieces:
        for m, v in p.items():
            out[m] = out.get(m, Fraction(0)) + v
    return out


def round_solution(
    cond: Condition, sol: Solution, *, k1: Fraction, k2: Fraction, delta: Fraction
) -> ExactCertificate:
    """Round ``sol`` to rationals and project sigma_0 so that the identity holds exactly."""
    cert = ExactCertificate(
        condition=cond,
        k1=k1,
        k2=k2,
        delta=delta,
        gram=_round_matrix(sol.gram),
        multiplier_grams=tuple(_round_matrix(q) for q in sol.multiplier_grams),
        lambdas=tuple(tuple(to_rational(v) for v in lam) for lam in sol.lambdas),
    )
    want = cert.target()
    for m, v in multiplier_sum(cert).items():
        want[m] = want.get(m, Fraction(0)) - v
    basis = cond.basis
    pairs: dict[Monomial, list[tuple[int, int]]] = {}
    for a, b in itertools.product(range(len(basis)), repeat=2):
        pairs.setdefault(_mul(basis[a], basis[b]), []).append((a, b))
    gram = [list(row) for row in cert.gram]
    for m, cells in pairs.items():
        have = sum((gram[a][b] for a, b in cells), Fraction(0))
        fix = (want.get(m, Fraction(0)) - have) / len(cells)
        for a, b in cells:
            gram[a][b] += fix
    # A residual monomial that no pair of basis monomials produces stays unmatched: check() fails.
    return replace(cert, gram=tuple(tuple(row) for row in gram))


def is_positive_definite(q: Matrix) -> bool:
    """Exact LDL^T in fmpq: True iff q is symmetric and every pivot is > 0."""
    n = len(q)
    a = [[fmpq(v.numerator, v.denominator) for v in row] for row in q]
    if any(a[i][j] != a[j][i] for i in range(n) for j in range(i)):
        return False
    for k in range(n):
        pivot = a[k][k]
        if not pivot > 0:
            return False
        for i in range(k + 1, n):
            f = a[i][k] / pivot
            if f == 0:
                continue
            for j in range(k + 1, n):
                a[i][j] -= f * a[k][j]
    return True


def check(cert: ExactCertificate) -> tuple[bool, str]:
    """Exact check of one condition: the identity, then positive definiteness of every Gram."""
    c = cert.condition
    if cert.delta <= 0:
        return False, f"{c.face}: margin delta = {cert.delta} is not > 0"
    if cert.k1 < 0 or cert.k2 < 0:
        return False, f"{c.face}: gains must be >= 0 (the enclosures assume it)"
    total = gram_poly(c.basis, cert.gram)
    for m, v in multiplier_sum(cert).items():
        total[m] = total.get(m, Fraction(0)) + v
    want = cert.target()
    diff = {m for m in set(total) | set(want) if total.get(m, 0) != want.get(m, 0)}
    if diff:
        return False, f"{c.face}: identity fails at {len(diff)} monomials, e.g. {sorted(diff)[0]}"
    for label, q in [("sigma_0", cert.gram)] + [
        (f"sigma[{name}]", g)
        for (name, _, _), g in zip(c.multipliers, cert.multiplier_grams, strict=True)
    ]:
        if not is_positive_definite(q):
            return False, f"{c.face}: Gram matrix of {label} is not positive definite"
    return True, "identity and positive definiteness checked exactly"
