"""The exact check in flint (sos/identity.py, exact.py) against Fraction oracles written here:
the identity matrix M x against exact.py's Fraction products, the Sylvester test against an
exact LDL^T in Fractions, the whole check against a Fraction re-implementation of it."""

from __future__ import annotations

import dataclasses
import itertools
import math
import pickle
from fractions import Fraction

import numpy as np
import pytest
from flint import fmpq_mat
from viscert.invariance.sos import sos_conditions, sos_search
from viscert.invariance.sos.exact import (
    ExactCertificate,
    Matrix,
    _definite_by_charpoly,
    check,
    gram_poly,
    is_positive_definite,
    multiplier_sum,
)
from viscert.invariance.sos.identity import as_poly, fq, identity_of, unknowns
from viscert.invariance.sos.reuse import round_and_check
from viscert.models.parameters import Scenario, default_scenario

#: A perturbation no rounding can absorb.
TINY = Fraction(1, 2**60)


def los(**changes: object) -> Scenario:
    return Scenario.from_dict({**default_scenario().to_dict(), "law": "los", **changes})


SCENARIOS = [los(), los(alpha=math.radians(40.0), L_s=5.0, r_d=2.0), default_scenario()]


def _random_matrix(rng: np.random.Generator, n: int) -> Matrix:
    q = rng.integers(-50, 50, size=(n, n))
    q = q + q.T
    den = int(rng.integers(1, 9))
    return tuple(tuple(Fraction(int(v), den) for v in row) for row in q)


def _random_certificate(rng: np.random.Generator, cond) -> ExactCertificate:
    def vec(size: int) -> tuple[Fraction, ...]:
        return tuple(Fraction(int(v), int(rng.integers(1, 9))) for v in rng.integers(-9, 9, size))

    return ExactCertificate(
        cond,
        Fraction(int(rng.integers(0, 9)), 3),
        Fraction(int(rng.integers(0, 9)), 7),
        Fraction(1, 5),
        _random_matrix(rng, len(cond.basis)),
        tuple(_random_matrix(rng, len(b)) for _, _, b in cond.multipliers),
        tuple(vec(len(m)) for _, _, m in cond.equalities),
    )


def _reference_ldl(q: Matrix) -> bool:
    """Exact LDL^T in Fractions: symmetric and every pivot > 0."""
    n = len(q)
    a = [list(row) for row in q]
    if any(a[i][j] != a[j][i] for i in range(n) for j in range(i)):
        return False
    for k in range(n):
        if not a[k][k] > 0:
            return False
        for i in range(k + 1, n):
            f = a[i][k] / a[k][k]
            for j in range(k + 1, n):
                a[i][j] -= f * a[k][j]
    return True


def _reference_check(cert: ExactCertificate) -> bool:
    """The check of exact.py written with Fraction polynomials only (the previous check)."""
    if cert.delta <= 0 or cert.k1 < 0 or cert.k2 < 0:
        return False
    total = gram_poly(cert.condition.basis, cert.gram)
    for m, v in multiplier_sum(cert).items():
        total[m] = total.get(m, Fraction(0)) + v
    want = cert.target()
    if any(total.get(m, 0) != want.get(m, 0) for m in set(total) | set(want)):
        return False
    return all(_reference_ldl(q) for q in (cert.gram, *cert.multiplier_grams))


@pytest.mark.parametrize("scenario", SCENARIOS, ids=["los", "wide", "measured"])
def test_identity_matrix_is_the_fraction_products(scenario: Scenario) -> None:
    rng = np.random.default_rng(5)
    for cond in sos_conditions(scenario, degree=4):
        cert = _random_certificate(rng, cond)
        identity = identity_of(cond)
        x = unknowns(
            [[fq(v) for v in row] for row in cert.gram],
            [[[fq(v) for v in row] for row in q] for q in cert.multiplier_grams],
            [[fq(v) for v in lam] for lam in cert.lambdas],
        )
        want = gram_poly(cond.basis, cert.gram)
        for m, v in multiplier_sum(cert).items():
            want[m] = want.get(m, Fraction(0)) + v
        assert as_poly(identity, identity.matrix * x) == {m: v for m, v in want.items() if v}
        target = {m: v for m, v in cert.target().items() if v}
        assert as_poly(identity, identity.target(cert.k1, cert.k2, cert.delta)) == target
        assert identity_of(cond) is identity  # built once per condition


def test_sylvester_agrees_with_an_exact_ldl() -> None:
    rng = np.random.default_rng(8)
    cases: list[Matrix] = []
    for n in (1, 2, 3, 4, 6, 10):
        for _ in range(30):
            b = rng.integers(-4, 5, size=(n, n))
            q = b @ b.T + rng.integers(-2, 3) * np.eye(n, dtype=np.int64)  # PD, PSD, indefinite
            cases.append(tuple(tuple(Fraction(int(v), 7) for v in row) for row in q))
    singular = np.ones((3, 3), dtype=np.int64)
    cases.append(tuple(tuple(Fraction(int(v)) for v in row) for row in singular))
    nearly = [[Fraction(1), Fraction(1)], [Fraction(1), Fraction(1) + TINY]]
    cases.append(tuple(map(tuple, nearly)))
    nearly[1][1] -= 2 * TINY
    cases.append(tuple(map(tuple, nearly)))
    asymmetric = ((Fraction(2), Fraction(1)), (Fraction(1) + TINY, Fraction(2)))
    cases.append(asymmetric)
    answers = [is_positive_definite(q) for q in cases]
    assert answers == [_reference_ldl(q) for q in cases]
    for q, answer in zip(cases, answers, strict=True):  # the fallback agrees on its own
        matrix = fmpq_mat(len(q), len(q), [fq(v) for row in q for v in row])
        if matrix == matrix.transpose():
            assert _definite_by_charpoly(matrix.numer_denom()[0]) is answer
    assert any(answers) and not all(answers)
    assert not is_positive_definite(asymmetric)


@pytest.mark.parametrize("scenario", SCENARIOS, ids=["los", "wide", "measured"])
def test_round_and_check_agrees_with_the_fraction_check(scenario: Scenario) -> None:
    """Real certificates pass both checks; each tampered copy fails both."""
    run = sos_search(scenario, degree=4, mode="least_k1", k2=2.0)
    assert run.verified and run.k1 is not None and run.k2 is not None
    conds = sos_conditions(scenario, degree=4)
    deltas = [c.delta for c in run.certificates]
    certs, checks = round_and_check(conds, run.sdp.solutions, deltas, k1=run.k1, k2=run.k2)
    assert [ok for ok, _ in checks] == [_reference_check(c) for c in certs]
    assert all(ok for ok, _ in checks)
    for cert in certs[:: max(1, len(certs) // 6)]:
        n = len(cert.gram)
        for a, b in itertools.islice(itertools.product(range(n), repeat=2), 0, None, 3):
            gram = [list(r) for r in cert.gram]
            gram[a][b] += TINY
            bad = dataclasses.replace(cert, gram=tuple(map(tuple, gram)))
            assert check(bad)[0] is _reference_check(bad) is False, (cert.condition.face, a, b)
        bad = dataclasses.replace(cert, k2=cert.k2 + TINY)
        assert check(bad)[0] is _reference_check(bad)
    wrong = dataclasses.replace(certs[0], gram=((Fraction(1), Fraction(0)),))
    assert not check(wrong)[0]  # a Gram of the wrong size fails, it does not raise


def _plain(cert: ExactCertificate) -> ExactCertificate:
    """The same certificate built from its Fractions (no flint column)."""
    return ExactCertificate(
        cert.condition,
        cert.k1,
        cert.k2,
        cert.delta,
        cert.gram,
        cert.multiplier_grams,
        cert.lambdas,
    )


@pytest.mark.parametrize("scenario", SCENARIOS[:1], ids=["los"])
def test_the_flint_column_is_the_fractions_and_is_checked_itself(scenario: Scenario) -> None:
    """A rounded certificate's flint column (what check reads) holds the numbers of its
    Fraction fields; a tampered column fails the check on its own; pickling keeps the
    Fractions only; random columns get the Fraction check's answer."""
    run = sos_search(scenario, degree=4, mode="least_k1", k2=2.0)
    conds = sos_conditions(scenario, degree=4)
    deltas = [c.delta for c in run.certificates]
    assert run.k1 is not None and run.k2 is not None
    certs, checks = round_and_check(conds, run.sdp.solutions, deltas, k1=run.k1, k2=run.k2)
    assert all(ok for ok, _ in checks)
    for cert in certs:
        x = cert.unknowns_fmpq
        assert x is not None
        plain = _plain(cert)
        assert plain.unknowns_fmpq is None and plain == cert and check(plain)[0]
        want = unknowns(
            [[fq(v) for v in row] for row in cert.gram],
            [[[fq(v) for v in row] for row in q] for q in cert.multiplier_grams],
            [[fq(v) for v in lam] for lam in cert.lambdas],
        )
        assert x == want
        copy = pickle.loads(pickle.dumps(cert))
        assert copy == cert and copy.unknowns_fmpq is None
    front = next(c for c in certs if len(c.gram) == 10)
    x = front.unknowns_fmpq
    assert x is not None
    of = ExactCertificate.of_unknowns
    for k in range(0, x.nrows(), 7):  # every 7th unknown, sigma_0, multipliers and lambdas
        bad = fmpq_mat(x)
        bad[k, 0] += fq(TINY)
        assert not check(of(front.condition, front.k1, front.k2, front.delta, bad))[0], k
    # Mass moved from sigma_0 to delta: identity kept, sigma_0 no longer positive definite.
    big = x[0, 0] + 1
    bad = fmpq_mat(x)
    bad[0, 0] -= big
    big_q = Fraction(int(big.p), int(big.q))
    ok, msg = check(of(front.condition, front.k1, front.k2, front.delta + big_q, bad))
    assert not ok and "positive definite" in msg
    short = fmpq_mat(x.nrows() - 1, 1, x.entries()[:-1])
    assert not check(of(front.condition, front.k1, front.k2, front.delta, short))[0]
    rng = np.random.default_rng(11)
    for cond in conds[::5]:
        cert = _random_certificate(rng, cond)
        column = unknowns(
            [[fq(v) for v in row] for row in cert.gram],
            [[[fq(v) for v in row] for row in q] for q in cert.multiplier_grams],
            [[fq(v) for v in lam] for lam in cert.lambdas],
        )
        flint_cert = of(cond, cert.k1, cert.k2, cert.delta, column)
        assert flint_cert == cert
        assert check(flint_cert)[0] is check(cert)[0] is _reference_check(cert)
