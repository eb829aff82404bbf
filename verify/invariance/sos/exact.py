"""Rounding of an SDP solution to rationals and its exact check (python-flint fmpq).

A numerical Gram matrix is not a proof. :func:`round_solution` rounds the multipliers
sigma_i (i >= 1) and lambda_j to dyadic rationals, then *projects* the rounded sigma_0 Gram
matrix onto the affine set where the polynomial identity holds exactly (Peyrl-Parrilo: for
a monomial basis the coefficient constraints have disjoint supports, so the projection is
"spread each coefficient's residual evenly over the entries that produce it").
:func:`check` then verifies, in exact rational arithmetic, the identity
-T - delta = sigma_0 + sum sigma_i g_i + sum lambda_j e_j coefficient by coefficient (one
exact fmpq_mat product, :mod:`viscert.invariance.sos.identity`), and that every Gram matrix is
positive definite (the signs of its exact characteristic polynomial's coefficients, in
flint). Only a passed check may become CERTIFIED. :func:`gram_poly` and
:func:`multiplier_sum` are the same products in Python Fractions: the oracle of the tests.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from flint import fmpq, fmpq_mat
from viscert.invariance.sos.identity import fq, identity_of, unknowns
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
    """Round ``sol`` to rationals and project sigma_0 so that the identity holds exactly.

    The residual -T - delta - (sigma_0 + sum sigma_i g_i + sum lambda_j e_j) of the rounded
    solution is one exact product in fmpq (:mod:`viscert.invariance.sos.identity`); each
    monomial's residual is spread evenly over the cells of sigma_0 that produce it.
    """
    identity = identity_of(cond)
    scale = 2**ROUND_BITS
    gram_n = _dyadic_cells(sol.gram)
    mult_n = [_dyadic_cells(q) for q in sol.multiplier_grams]
    lam_n = [_dyadic(np.asarray(lam, dtype=np.float64)) for lam in sol.lambdas]
    flat = [v for row in gram_n for v in row]
    flat += [v for q in mult_n for row in q for v in row] + [v for lam in lam_n for v in lam]
    residual = (identity.target(k1, k2, delta) - identity.times_dyadic(flat, scale)).entries()
    fix = [v / c if c else v for v, c in zip(residual, identity.cells_per_row, strict=True)]
    n = len(cond.basis)
    cells = [
        fmpq(v, scale) + fix[r] for v, r in zip(flat, identity.gram_rows, strict=False)
    ]  # sigma_0 first
    gram = tuple(
        tuple(Fraction(int(v.p), int(v.q)) for v in cells[a * n : (a + 1) * n]) for a in range(n)
    )
    # A residual monomial that no pair of basis monomials produces stays unmatched: check() fails.
    return ExactCertificate(
        condition=cond,
        k1=k1,
        k2=k2,
        delta=delta,
        gram=tuple(gram),
        multiplier_grams=tuple(
            tuple(tuple(Fraction(v, scale) for v in row) for row in q) for q in mult_n
        ),
        lambdas=tuple(tuple(Fraction(v, scale) for v in lam) for lam in lam_n),
    )


def _dyadic_cells(q: np.ndarray) -> list[list[int]]:
    """The numerators of :func:`_round_matrix`'s entries (over 2**ROUND_BITS)."""
    return _dyadic((q + q.T) / 2)


def _dyadic(values: np.ndarray) -> Any:
    """round(v * 2**ROUND_BITS) of every entry, as Python ints (nested lists like ``values``).

    np.rint of the exact product is Python's round() (both round half to even); values whose
    numerator may not fit an int64 (or NaN / inf, where round() raises) go through round().
    """
    scaled = np.rint(values * float(2**ROUND_BITS))
    if np.all(np.abs(scaled) < 2.0**62):
        return scaled.astype(np.int64).tolist()
    scale = 2**ROUND_BITS
    if values.ndim == 1:
        return [round(float(v) * scale) for v in values]
    return [[round(float(v) * scale) for v in row] for row in values]


def is_positive_definite(q: Matrix | Sequence[Sequence[fmpq]]) -> bool:
    """True iff q is symmetric and positive definite, decided exactly.

    On the integer matrix A = D q (D > 0 the common denominator: same definiteness), one
    exact characteristic polynomial in flint, det(x I - A) = sum_k c_k x^k: a symmetric A
    has real eigenvalues, and real roots are all > 0 iff the coefficients alternate strictly
    in sign, (-1)^(n-k) c_k > 0 for every k (they are the elementary symmetric functions of
    the eigenvalues, with alternating signs; conversely p(-x) then has positive coefficients
    and no root x >= 0). The same answer as an exact LDL^T with every pivot > 0, which
    tests/test_sos_identity.py checks.
    """
    n = len(q)
    a = [[v if isinstance(v, fmpq) else fq(v) for v in row] for row in q]
    if n == 0 or any(len(row) != n for row in a):
        return n == 0
    matrix = fmpq_mat(n, n, [v for row in a for v in row])
    if matrix != matrix.transpose():
        return False
    numerators, _ = matrix.numer_denom()
    coefficients = numerators.charpoly().coeffs()
    if len(coefficients) != n + 1:
        return False  # a leading coefficient vanished: cannot happen for x^n + ...
    return all(c * (-1) ** (n - k) > 0 for k, c in enumerate(coefficients))


def _shaped(cert: ExactCertificate) -> bool:
    """True iff every Gram matrix and lambda has the size its basis asks for."""
    c = cert.condition

    def square(q: Matrix, n: int) -> bool:
        return len(q) == n and all(len(row) == n for row in q)

    return (
        square(cert.gram, len(c.basis))
        and len(cert.multiplier_grams) == len(c.multipliers)
        and all(
            square(q, len(b))
            for (_, _, b), q in zip(c.multipliers, cert.multiplier_grams, strict=True)
        )
        and len(cert.lambdas) == len(c.equalities)
        and all(
            len(lam) == len(m) for (_, _, m), lam in zip(c.equalities, cert.lambdas, strict=True)
        )
    )


def check(cert: ExactCertificate) -> tuple[bool, str]:
    """Exact check of one condition: the identity, then positive definiteness of every Gram.

    The identity is checked as one exact product M x = -T - delta in fmpq
    (:mod:`viscert.invariance.sos.identity`), every coefficient compared.
    """
    c = cert.condition
    if cert.delta <= 0:
        return False, f"{c.face}: margin delta = {cert.delta} is not > 0"
    if cert.k1 < 0 or cert.k2 < 0:
        return False, f"{c.face}: gains must be >= 0 (the enclosures assume it)"
    if not _shaped(cert):
        return False, f"{c.face}: a Gram matrix or lambda does not match its monomial basis"
    gram = [[fq(v) for v in row] for row in cert.gram]
    grams = [[[fq(v) for v in row] for row in q] for q in cert.multiplier_grams]
    identity = identity_of(c)
    x = unknowns(gram, grams, [[fq(v) for v in lam] for lam in cert.lambdas])
    total = (identity.matrix * x).entries()
    want = identity.target(cert.k1, cert.k2, cert.delta).entries()
    diff = [m for m, r in identity.rows.items() if total[r] != want[r]]
    if diff:
        return False, f"{c.face}: identity fails at {len(diff)} monomials, e.g. {sorted(diff)[0]}"
    for label, q in [("sigma_0", gram)] + [
        (f"sigma[{name}]", g) for (name, _, _), g in zip(c.multipliers, grams, strict=True)
    ]:
        if not is_positive_definite(q):
            return False, f"{c.face}: Gram matrix of {label} is not positive definite"
    return True, "identity and positive definiteness checked exactly"
