"""Rounding of an SDP solution to rationals and its exact check (python-flint fmpq).

A numerical Gram matrix is not a proof. :func:`round_solution` rounds the multipliers
sigma_i (i >= 1) and lambda_j to dyadic rationals, then *projects* the rounded sigma_0 Gram
matrix onto the affine set where the polynomial identity holds exactly (Peyrl-Parrilo: for
a monomial basis the coefficient constraints have disjoint supports, so the projection is
"spread each coefficient's residual evenly over the entries that produce it").
:func:`check` then verifies, in exact rational arithmetic, the identity
-T - delta = sigma_0 + sum sigma_i g_i + sum lambda_j e_j coefficient by coefficient (one
exact integer product, :mod:`viscert.invariance.sos.identity`), and that every Gram matrix is
positive definite (Sylvester's criterion on flint's exact fraction-free LU; the signs of the
exact characteristic polynomial when the LU pivots). The numbers stay in flint from the
rounding to the check; Fractions are made only when a certificate is read
(:class:`ExactCertificate`). Only a passed check may become CERTIFIED. :func:`gram_poly` and
:func:`multiplier_sum` are the same products in Python Fractions: the oracle of the tests.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
from flint import fmpq, fmpq_mat, fmpz_mat
from viscert.invariance.sos.identity import Identity, fq, identity_of, unknowns
from viscert.invariance.sos.polynomial import Monomial, Poly
from viscert.invariance.sos.putinar import ZERO, Condition, Solution, _mul

#: Multipliers are rounded to multiples of 2**-ROUND_BITS before the projection.
ROUND_BITS = 40
ARITHMETIC = "exact rational check (python-flint fmpq) of a rounded SDP solution"
NUMERICAL = "numerical SDP solution (Clarabel, float64; not a proof)"

Matrix = tuple[tuple[Fraction, ...], ...]


#: The fields a certificate made by :func:`round_solution` materialises on first read.
LAZY_FIELDS = ("gram", "multiplier_grams", "lambdas")


@dataclass(frozen=True)
class ExactCertificate:
    """The rational data of one condition's certificate: enough to re-check it alone.

    A certificate made by :func:`round_solution` also holds its unknowns x in flint
    (:attr:`unknowns_fmpq`, in :mod:`viscert.invariance.sos.identity`'s order), which
    :func:`check` reads directly, and makes its Fraction fields from them on first read:
    most certificates of a search are checked and never read as Fractions, and building
    ~1,000 Fractions per search was a sixth of the exact check's time. The two forms are
    the same numbers; ``dataclasses.replace`` never copies :attr:`unknowns_fmpq`
    (``init=False``), so a changed copy is checked from its own Fractions.
    """

    condition: Condition
    k1: Fraction
    k2: Fraction
    delta: Fraction
    gram: Matrix
    multiplier_grams: tuple[Matrix, ...]
    lambdas: tuple[tuple[Fraction, ...], ...]
    unknowns_fmpq: fmpq_mat | None = field(default=None, init=False, repr=False, compare=False)

    @classmethod
    def of_unknowns(
        cls, condition: Condition, k1: Fraction, k2: Fraction, delta: Fraction, x: fmpq_mat
    ) -> ExactCertificate:
        """The certificate whose unknowns are the column ``x`` (shaped as the condition's
        identity asks: :func:`round_solution` checks it); its Fractions are made on first read."""
        cert = object.__new__(cls)
        for name, value in (
            ("condition", condition),
            ("k1", k1),
            ("k2", k2),
            ("delta", delta),
            ("unknowns_fmpq", x),
        ):
            object.__setattr__(cert, name, value)
        return cert

    def __getattr__(self, name: str) -> Any:
        """A Fraction field of a certificate made by :meth:`of_unknowns`, made on first read
        (only called when ordinary lookup fails)."""
        x = self.__dict__.get("unknowns_fmpq")
        if name not in LAZY_FIELDS or x is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        values = dict(zip(LAZY_FIELDS, _fractions(identity_of(self.condition), x), strict=True))
        for field_name, value in values.items():
            object.__setattr__(self, field_name, value)
        return values[name]

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled (and copied) by its fields: the flint column stays behind."""
        return (
            type(self),
            (
                self.condition,
                self.k1,
                self.k2,
                self.delta,
                self.gram,
                self.multiplier_grams,
                self.lambdas,
            ),
        )

    def relabelled(self, condition: Condition) -> ExactCertificate:
        """The same numbers for ``condition``, a copy of this one's condition up to its labels
        (same basis, multipliers and equalities: the unknowns mean the same)."""
        x = self.unknowns_fmpq
        if x is None:
            return dataclasses.replace(self, condition=condition)
        return ExactCertificate.of_unknowns(condition, self.k1, self.k2, self.delta, x)

    def target(self) -> Poly:
        """-T - delta, the polynomial the multipliers must reproduce."""
        c = self.condition
        out: Poly = {}
        for p, w in ((c.base, Fraction(1)), (c.p1, self.k1), (c.p2, self.k2)):
            for m, v in p.items():
                out[m] = out.get(m, Fraction(0)) - w * v
        out[ZERO] = out.get(ZERO, Fraction(0)) - self.delta
        return {m: v for m, v in out.items() if v != 0}


def _fraction(v: fmpq) -> Fraction:
    return Fraction(int(v.p), int(v.q))


def _fractions(
    identity: Identity, x: fmpq_mat
) -> tuple[Matrix, tuple[Matrix, ...], tuple[tuple[Fraction, ...], ...]]:
    """sigma_0's Gram, the multiplier Grams and the lambdas of the column x, as Fractions."""
    values = [_fraction(v) for v in x.entries()]
    blocks = [
        values[start:end]
        for start, end in zip(identity.starts[:-1], identity.starts[1:], strict=True)
    ]
    grams = []
    lambdas = []
    for block, shape in zip(blocks, identity.shapes, strict=True):
        if len(shape) == 2:
            n = shape[0]
            grams.append(tuple(tuple(block[a * n : (a + 1) * n]) for a in range(n)))
        else:
            lambdas.append(tuple(block))
    return grams[0], tuple(grams[1:]), tuple(lambdas)


def to_rational(x: float, bits: int = ROUND_BITS) -> Fraction:
    return Fraction(round(float(x) * 2**bits), 2**bits)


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

    Every unknown is rounded to a multiple of 2**-ROUND_BITS (Gram matrices symmetrised
    first), in numpy, and converted to flint once; the residual
    -T - delta - (sigma_0 + sum sigma_i g_i + sum lambda_j e_j) of the rounded solution is
    one exact integer product, and each monomial's residual is spread evenly over the cells
    of sigma_0 that produce it. A residual
    monomial that no pair of basis monomials produces stays unmatched: :func:`check` fails.
    A solution of the wrong shape is returned rounded, unprojected: :func:`check` fails.
    """
    identity = identity_of(cond)
    arrays = [np.asarray(sol.gram, dtype=np.float64)]
    arrays += [np.asarray(q, dtype=np.float64) for q in sol.multiplier_grams]
    arrays = [(q + q.T) / 2 if q.ndim == 2 and q.shape[0] == q.shape[1] else q for q in arrays]
    arrays += [np.asarray(lam, dtype=np.float64) for lam in sol.lambdas]
    scale = 2**ROUND_BITS
    if tuple(a.shape for a in arrays) != identity.shapes:
        gram, *mults = (_dyadic(q) for q in arrays[: 1 + len(sol.multiplier_grams)])
        lams = [_dyadic(lam) for lam in arrays[1 + len(sol.multiplier_grams) :]]
        return ExactCertificate(
            condition=cond,
            k1=k1,
            k2=k2,
            delta=delta,
            gram=tuple(tuple(Fraction(v, scale) for v in row) for row in gram),
            multiplier_grams=tuple(
                tuple(tuple(Fraction(v, scale) for v in row) for row in q) for q in mults
            ),
            lambdas=tuple(tuple(Fraction(v, scale) for v in lam) for lam in lams),
        )
    flat = _dyadic(np.concatenate([a.ravel() for a in arrays]))
    numerators = fmpz_mat(len(flat), 1, flat)
    residual = identity.target(k1, k2, delta) - identity.times_integer(numerators, scale)
    fix = [
        v / c if c else v for v, c in zip(residual.entries(), identity.cells_per_row, strict=True)
    ]
    cells = (fmpq_mat(numerators) / scale).entries()
    for k, r in enumerate(identity.gram_rows):  # sigma_0's cells come first in x
        cells[k] += fix[r]
    x = fmpq_mat(len(cells), 1, cells)
    return ExactCertificate.of_unknowns(cond, k1, k2, delta, x)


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
    """True iff q is symmetric and positive definite, decided exactly (:func:`_definite`)."""
    n = len(q)
    a = [[v if isinstance(v, fmpq) else fq(v) for v in row] for row in q]
    if n == 0 or any(len(row) != n for row in a):
        return n == 0
    return _definite(fmpq_mat(n, n, [v for row in a for v in row]))


def _definite(matrix: fmpq_mat) -> bool:
    """True iff the square ``matrix`` is symmetric and positive definite, decided exactly.

    Sylvester's criterion on the integer matrix A = D q (D > 0 the common denominator: same
    definiteness), read off flint's fraction-free LU P A = L D'^-1 U: when P = I the leading
    k x k block of A is L_k D'_k^-1 U_k (triangular factors), so the k-th leading minor is
    prod_{i<k} L_ii U_ii / D'_ii, and every minor is > 0 iff every L_ii U_ii D'_ii > 0.
    A row swap or a zero on a diagonal (a vanishing minor, or a factorisation this reading
    does not cover) falls back to :func:`_definite_by_charpoly`. 3-5x faster than the
    characteristic polynomial alone on a 10 x 10 Gram matrix; tests/test_sos_identity.py
    checks both against an exact LDL^T.
    """
    n = matrix.nrows()
    if matrix.ncols() != n or matrix != matrix.transpose():
        return False
    numerators, _ = matrix.numer_denom()
    p, lower, d, upper = numerators.fflu()
    signs = [lower[i, i] * d[i, i] * upper[i, i] for i in range(n)]
    if not p.is_one() or any(v == 0 for v in signs):
        return _definite_by_charpoly(numerators)
    return all(v > 0 for v in signs)


def _definite_by_charpoly(a: fmpz_mat) -> bool:
    """True iff the symmetric integer matrix ``a`` is positive definite, decided exactly.

    One exact characteristic polynomial in flint, det(x I - A) = sum_k c_k x^k: a symmetric A
    has real eigenvalues, and real roots are all > 0 iff the coefficients alternate strictly
    in sign, (-1)^(n-k) c_k > 0 for every k (they are the elementary symmetric functions of
    the eigenvalues, with alternating signs; conversely p(-x) then has positive coefficients
    and no root x >= 0).
    """
    n = a.nrows()
    coefficients = a.charpoly().coeffs()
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
    (:mod:`viscert.invariance.sos.identity`), every coefficient compared; x is the
    certificate's flint column when :func:`round_solution` made it, else its Fractions'.
    """
    c = cert.condition
    if cert.delta <= 0:
        return False, f"{c.face}: margin delta = {cert.delta} is not > 0"
    if cert.k1 < 0 or cert.k2 < 0:
        return False, f"{c.face}: gains must be >= 0 (the enclosures assume it)"
    identity = identity_of(c)
    x = cert.unknowns_fmpq
    if x is None:
        if not _shaped(cert):
            return False, f"{c.face}: a Gram matrix or lambda does not match its monomial basis"
        x = unknowns(
            [[fq(v) for v in row] for row in cert.gram],
            [[[fq(v) for v in row] for row in q] for q in cert.multiplier_grams],
            [[fq(v) for v in lam] for lam in cert.lambdas],
        )
    elif (x.nrows(), x.ncols()) != (identity.starts[-1], 1):
        return False, f"{c.face}: a Gram matrix or lambda does not match its monomial basis"
    total = identity.times(x)
    want = identity.target(cert.k1, cert.k2, cert.delta)
    if total != want:
        t, w = total.entries(), want.entries()
        diff = [m for m, r in identity.rows.items() if t[r] != w[r]]
        return False, f"{c.face}: identity fails at {len(diff)} monomials, e.g. {sorted(diff)[0]}"
    values = x.entries()
    labels = ["sigma_0"] + [f"sigma[{name}]" for name, _, _ in c.multipliers]
    for label, start, shape in zip(labels, identity.starts, identity.shapes, strict=False):
        n = shape[0]
        if not _definite(fmpq_mat(n, n, values[start : start + n * n])):
            return False, f"{c.face}: Gram matrix of {label} is not positive definite"
    return True, "identity and positive definiteness checked exactly"
