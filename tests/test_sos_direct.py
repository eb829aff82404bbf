"""The SOS programme built directly for Clarabel (sos/conic.py, sos/direct.py) against the
cvxpy path it replaces: same identity, same answers, and the same exact check decides."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from fractions import Fraction

import numpy as np
import pytest
from test_gains import least_k1_closed_form
from viscert.cli import check_sos
from viscert.invariance.certificate import Verdict
from viscert.invariance.sos import certificate_of_run, sos_conditions, sos_search
from viscert.invariance.sos import direct as direct_module
from viscert.invariance.sos.backends import SosBackend, solve_sdp
from viscert.invariance.sos.certificate_file import dumps
from viscert.invariance.sos.conic import SQRT2, coefficients, layout, shape_of, svec_pairs, unsvec
from viscert.invariance.sos.exact import ExactCertificate, check, gram_poly, multiplier_sum
from viscert.invariance.sos.putinar import SDPStatus, Solution
from viscert.invariance.sos.reuse import (
    fresh_conditions,
    gain_free,
    round_and_check,
    search_conditions,
)
from viscert.invariance.sos.symmetry import distinct, mapped
from viscert.invariance.sos.symmetry import key as symmetry_key
from viscert.models.parameters import Gains, Scenario, default_scenario

#: The two back ends solve the same programme: their least k1 agree this closely.
AGREE_RTOL = 1e-6
#: The closed form is itself a numerical maximisation: allow it this much excess.
ORACLE_RTOL = 1e-9
#: What degree 4 reaches on these scenarios (as DEGREE4_RTOL of tests/test_sos.py).
DEGREE4_RTOL = 1e-5
#: Float products of the layout against exact ones.
FLOAT_ATOL = 1e-12
#: A perturbation no rounding can absorb.
TINY = Fraction(1, 2**60)
K2 = 2.0


def los(**changes: object) -> Scenario:
    """The default scenario with the line-of-sight law named explicitly, and ``changes``."""
    return Scenario.from_dict({**default_scenario().to_dict(), "law": "los", **changes})


#: A few scenarios: the default, a faster leader, a wider camera with a longer range.
SCENARIOS = {
    "default": los(),
    "fast leader": los(u_LM=0.8, w_LM=0.4),
    "wide camera": los(alpha=math.radians(40.0), L_s=5.0, r_d=2.0),
}


def test_svec_order_and_scaling_is_clarabels() -> None:
    """Upper triangle column by column, off-diagonals times sqrt 2: <svec X, svec Y> = <X, Y>."""
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 5):
        x, y = rng.normal(size=(2, n, n))
        x, y = x + x.T, y + y.T
        pairs = svec_pairs(n)
        assert pairs == [(i, j) for j in range(n) for i in range(n) if i <= j]

        def svec(m: np.ndarray) -> np.ndarray:
            return np.array([m[i, j] * (1.0 if i == j else SQRT2) for i, j in pairs])  # noqa: B023

        np.testing.assert_allclose(svec(x) @ svec(y), np.sum(x * y), rtol=1e-12, atol=0)
        np.testing.assert_allclose(unsvec(svec(x), n), x, rtol=0, atol=FLOAT_ATOL)


def test_layout_reproduces_the_polynomial_identity() -> None:
    """A x (the precomputed pattern) equals sum sigma_i g_i + sum lambda_j e_j, computed exactly
    with exact.py's own products, for random multipliers on every face shape."""
    rng = np.random.default_rng(11)
    for cond in sos_conditions(SCENARIOS["wide camera"], degree=4)[::4]:
        shape = shape_of(cond)
        lay = layout(shape)
        coef = coefficients(cond, shape)
        x = np.zeros(lay.columns)
        grams = []
        for size, first in zip(lay.gram_sizes, lay.gram_starts, strict=True):
            q = rng.normal(size=(size, size))
            q = np.round((q + q.T) * 2**10) / 2**10  # dyadic: exact in floats and Fractions
            grams.append(q)
            x[first : first + size * (size + 1) // 2] = [
                q[i, j] * (1.0 if i == j else SQRT2) for i, j in svec_pairs(size)
            ]
        lambdas = []
        for size, first in zip(lay.lambda_sizes, lay.lambda_starts, strict=True):
            lam = np.round(rng.normal(size=size) * 2**10) / 2**10
            lambdas.append(lam)
            x[first : first + size] = lam
        got = np.zeros(len(lay.rows))
        np.add.at(got, lay.row, lay.scale * coef[lay.term] * x[lay.col])

        def exact(q: np.ndarray) -> tuple[tuple[Fraction, ...], ...]:
            return tuple(tuple(Fraction(float(v)) for v in r) for r in q)

        cert = ExactCertificate(
            cond,
            Fraction(0),
            Fraction(0),
            Fraction(1),
            exact(grams[0]),
            tuple(exact(q) for q in grams[1:]),
            tuple(tuple(Fraction(float(v)) for v in lam) for lam in lambdas),
        )
        want = gram_poly(cond.basis, cert.gram)
        for m, v in multiplier_sum(cert).items():
            want[m] = want.get(m, Fraction(0)) + v
        expected = np.zeros(len(lay.rows))
        for m, v in want.items():
            expected[lay.index[m]] += float(v)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=FLOAT_ATOL, err_msg=cond.face)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_both_backends_agree_on_the_least_k1_and_both_are_exactly_checked(name: str) -> None:
    scenario = SCENARIOS[name]
    runs = {
        backend: sos_search(scenario, degree=4, mode="least_k1", k2=K2, backend=backend)
        for backend in SosBackend
    }
    for backend, run in runs.items():
        assert run.verified, (backend, [msg for ok, msg in run.checks if not ok])
        assert len(run.certificates) == len(sos_conditions(scenario, degree=4))
        # every certificate, copies of repeated conditions included, passes the check again
        assert all(check(c)[0] for c in run.certificates)
    k1 = {backend: float(run.k1) for backend, run in runs.items() if run.k1 is not None}
    np.testing.assert_allclose(
        k1[SosBackend.CLARABEL], k1[SosBackend.CVXPY], rtol=AGREE_RTOL, atol=0
    )
    exact = least_k1_closed_form(scenario, K2)
    assert exact * (1 - ORACLE_RTOL) <= k1[SosBackend.CLARABEL] <= exact * (1 + DEGREE4_RTOL)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_both_backends_certify_the_same_gains(name: str) -> None:
    """Just above the least k1 both certify; just below (outside the oracle) neither does."""
    scenario = SCENARIOS[name]
    exact = least_k1_closed_form(scenario, K2)
    for factor, expected in ((1.01, Verdict.CERTIFIED), (0.98, Verdict.UNKNOWN)):
        probe = dataclasses.replace(
            scenario, gains=dataclasses.replace(scenario.gains, k1=exact * factor, k2=K2)
        )
        for backend in SosBackend:
            run = sos_search(probe, degree=4, mode="margin", backend=backend)
            assert certificate_of_run(probe, run).verdict is expected, (backend, factor)


def test_direct_certificates_pass_check_sos_and_tampered_ones_fail(tmp_path) -> None:
    scenario = SCENARIOS["fast leader"]
    run = sos_search(scenario, degree=4, mode="margin", backend=SosBackend.CLARABEL)
    assert run.verified
    path = tmp_path / "direct.json"
    path.write_text(dumps(scenario, run.degree, run.certificates))
    assert check_sos.run(argparse.Namespace(file=str(path))) == 0
    data = json.loads(path.read_text())
    front = next(i for i, c in enumerate(data["conditions"]) if c["face"] == "front")
    gram = data["conditions"][front]["gram"]
    gram[1][2] = str(Fraction(gram[1][2]) + TINY)  # one entry: the matrix is not symmetric
    path.write_text(json.dumps(data))
    assert check_sos.run(argparse.Namespace(file=str(path))) == 1
    gram[2][1] = gram[1][2]  # symmetric again, but the identity fails
    path.write_text(json.dumps(data))
    assert check_sos.run(argparse.Namespace(file=str(path))) == 1


def _flipped(p: dict, flip: tuple[int, ...]) -> dict:
    """p(F x) by brute force: substitute -x_v for x_v, term by term."""
    return {m: v * (-1) ** sum(m[i] for i in flip) for m, v in p.items()}


def test_copies_up_to_a_sign_flip_are_found_and_mapped() -> None:
    """Repeated conditions and mirror images (sin phi -> -sin phi) are solved once; each copy
    is the image of its distinct condition, and gets its own rounded, checked certificate."""
    scenario = SCENARIOS["default"]
    conds = sos_conditions(scenario, degree=4)
    unique, copies = distinct(conds)
    assert len(copies) == len(conds)
    assert any(flip for _, flip in copies)  # the default formation is mirror symmetric
    assert len(unique) < len({symmetry_key(c) for c in conds}) < len(conds)
    for cond, (i, flip) in zip(conds, copies, strict=True):
        for mine, theirs in ((cond.base, unique[i].base), (cond.p1, unique[i].p1)):
            assert mine == _flipped(theirs, flip)
    run = sos_search(scenario, degree=4, mode="margin")
    assert [c.condition for c in run.certificates] == conds
    assert run.verified and all(check(c)[0] for c in run.certificates)


def test_a_mapped_solution_satisfies_the_mirrored_identity() -> None:
    """sigma(F x) with D Q D: compare the coefficients of both sides for random Grams."""
    conds = sos_conditions(SCENARIOS["default"], degree=4)
    unique, copies = distinct(conds)
    rng = np.random.default_rng(2)
    cond, (i, flip) = next((c, p) for c, p in zip(conds, copies, strict=True) if p[1])
    source = unique[i]

    def sym(n: int) -> np.ndarray:
        q = rng.normal(size=(n, n))
        return np.round((q + q.T) * 2**8) / 2**8

    sol = Solution(
        sym(len(source.basis)),
        tuple(sym(len(b)) for _, _, b in source.multipliers),
        tuple(np.round(rng.normal(size=len(m)) * 2**8) / 2**8 for _, _, m in source.equalities),
        0.5,
    )
    image = mapped(sol, cond, flip)

    def total(c, s: Solution) -> dict:
        cert = ExactCertificate(
            c,
            Fraction(0),
            Fraction(0),
            Fraction(0),
            tuple(tuple(Fraction(float(v)) for v in r) for r in s.gram),
            tuple(
                tuple(tuple(Fraction(float(v)) for v in r) for r in q) for q in s.multiplier_grams
            ),
            tuple(tuple(Fraction(float(v)) for v in lam) for lam in s.lambdas),
        )
        out = gram_poly(c.basis, cert.gram)
        for m, v in multiplier_sum(cert).items():
            out[m] = out.get(m, Fraction(0)) + v
        return {m: v for m, v in out.items() if v != 0}

    assert total(cond, image) == _flipped(total(source, sol), flip)


def test_a_solver_status_other_than_solved_never_certifies(monkeypatch) -> None:
    """Clarabel stopped after 3 iterations: "MaxIterations" is UNKNOWN, no certificate."""
    monkeypatch.setattr(direct_module, "SOLVER_ATTEMPTS", ({"max_iter": 3},))
    scenario = SCENARIOS["default"]
    conds = sos_conditions(scenario, degree=4)
    result = solve_sdp(conds, k1=None, k2=K2, mode="least_k1", backend="clarabel")
    assert result.status is SDPStatus.UNKNOWN and result.solutions == ()
    run = sos_search(scenario, degree=4, mode="margin")
    assert certificate_of_run(scenario, run).verdict is Verdict.UNKNOWN


def test_infeasible_gains_get_no_solution_from_either_backend() -> None:
    """k2 below the side-face bound w_LM / alpha: no k1 at all. The direct path sees it on the
    constant side-face conditions before solving; the cvxpy path ends without "optimal"."""
    scenario = SCENARIOS["default"]
    k2 = 0.9 * scenario.leader.w_LM / scenario.sensor.alpha
    conds = sos_conditions(scenario, degree=4)
    direct = solve_sdp(conds, k1=None, k2=k2, mode="least_k1", backend="clarabel")
    assert direct.status is SDPStatus.INFEASIBLE and direct.solutions == ()
    baseline = solve_sdp(conds, k1=None, k2=k2, mode="least_k1", backend="cvxpy")
    assert baseline.status is not SDPStatus.OPTIMAL and baseline.solutions == ()
    assert direct.sizes == baseline.sizes


def test_unknown_backend_and_mode_are_rejected() -> None:
    conds = sos_conditions(SCENARIOS["default"], degree=4)
    with pytest.raises(ValueError, match="backend"):
        solve_sdp(conds, k1=None, k2=K2, mode="least_k1", backend="mosek")
    with pytest.raises(ValueError, match="mode"):
        solve_sdp(conds, k1=None, k2=K2, mode="fastest", backend="clarabel")


def test_conditions_are_cached_across_gains_only_when_no_part_depends_on_them() -> None:
    scenario = SCENARIOS["wide camera"]
    assert gain_free(scenario)
    other = dataclasses.replace(scenario, gains=Gains(7.0, 0.5))
    fresh = fresh_conditions(other, degree=4)
    assert search_conditions(scenario, degree=4) == fresh == search_conditions(other, degree=4)
    assert search_conditions(SCENARIOS["default"], degree=4) != fresh
    # the checker of certificate files re-derives: sos_conditions is never the cache
    assert sos_conditions(scenario, degree=4) is not search_conditions(scenario, degree=4)


def test_a_failed_check_of_a_repeated_condition_is_redone_for_every_copy() -> None:
    conds = sos_conditions(SCENARIOS["default"], degree=4)
    unique, copies = distinct(conds)
    group_of = [i for i, flip in copies if not flip]
    first = next(i for i in range(len(unique)) if group_of.count(i) > 1)
    group = [c for c, (i, flip) in zip(conds, copies, strict=True) if i == first and not flip]
    assert len({c.face for c in group}) > 1  # copies across faces: messages must differ
    sol = Solution(np.array([[1.0]]), (), (), 0.0)
    deltas = [Fraction(0)] * len(group)
    certs, checks = round_and_check(
        group, (sol,) * len(group), deltas, k1=Fraction(2), k2=Fraction(1)
    )
    assert [c.condition for c in certs] == group
    assert all(not ok for ok, _ in checks)
    assert all(msg.startswith(f"{c.face}: ") for (_, msg), c in zip(checks, group, strict=True))
