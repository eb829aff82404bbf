"""The generated straight-line interval kernels against the op-by-op interpreter and dense points.

Trying to break the kernel (viscert.arithmetic.interval_kernel): for random trees and random
batches of boxes (wide, thin, degenerate, touching 0, unbounded) its enclosures must equal the
interpreter's bit for bit on every backend (numpy, Filippov, arb) and contain dense float and
50-digit mpmath point values; the face enclosures of the branch and bound (stacked boxes and
midpoints, the combined parts+gradients program) must equal the reference path (the
interpreter, separate programs) and contain the robust margin at dense points.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction
from typing import Any

import mpmath
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from test_interval import EVAL_ATOL, EVAL_RTOL, _expressions, compile_or_reject
from viscert.arithmetic import interval_codegen as ic
from viscert.arithmetic.arb import ArbIntervals, arb_box, arb_point
from viscert.arithmetic.face_lifting import FilippovIntervals
from viscert.arithmetic.interval import Interval, NumpyIntervals
from viscert.arithmetic.interval_kernel import kernel_source
from viscert.invariance import margin_enclosure as me
from viscert.invariance.robust import robust_margin
from viscert.models.codegen import MPMATH_MODULES, to_numpy
from viscert.models.numeric import face_models, scenario_vector
from viscert.models.parameters import FollowerLaw, LawKind, Scenario, default_scenario

A, B = sp.symbols("a b", real=True)
#: Boxes per random batch, and dense points per box.
BATCH = 12
SAMPLES = 48
#: Digits of the mpmath oracle, and its own error (its wrap() rounds pi - fmod(...)).
ORACLE_DIGITS = 50
ORACLE_TOL = 1e-40

#: Box ends that stress the special cases: 0, +-inf, pi/2 (tan's pole), pi (wrap's jump).
SPECIAL = [0.0, -0.0, np.inf, -np.inf, np.pi / 2, np.pi, -np.pi, 1e300, -1e300]


def _batch(draw: Any) -> tuple[np.ndarray, np.ndarray]:
    """BATCH random boxes (lo <= hi) per variable: ordinary, thin, degenerate and special."""
    ends = st.one_of(st.floats(-6, 6), st.sampled_from(SPECIAL))
    lo, hi = [], []
    for _ in range(BATCH):
        a, b = draw(ends), draw(ends)
        if draw(st.booleans()):
            b = a + draw(st.sampled_from([0.0, 1e-12, 1e-3, 0.5]))
        lo.append(min(a, b))
        hi.append(max(a, b))
    return np.array(lo), np.array(hi)


@st.composite
def _boxes(draw: Any) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    return _batch(draw), _batch(draw)


def _same(x: Any, y: Any) -> bool:
    """Bit-for-bit equal arrays (NaN == NaN, and -0.0 != 0.0)."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    return bool(
        np.array_equal(np.signbit(x), np.signbit(y)) and np.array_equal(x, y, equal_nan=True)
    )


@given(_expressions(), _expressions(), _boxes())
def test_kernel_equals_the_interpreter_on_numpy_backends(
    e1: sp.Expr, e2: sp.Expr, boxes: Any
) -> None:
    program = compile_or_reject([e1, e2, e1 * e2])
    (a_lo, a_hi), (b_lo, b_hi) = boxes
    inputs = [Interval(a_lo, a_hi), Interval(b_lo, b_hi)]
    for backend in (NumpyIntervals, FilippovIntervals):
        with np.errstate(all="ignore"):
            fast, fast_flags = ic.run(program, backend, inputs)
            slow, slow_flags = ic.interpret(program, backend, inputs)
        for f, s in zip(fast, slow, strict=True):
            assert _same(f.lo, s.lo) and _same(f.hi, s.hi)
        for f, s in zip(fast_flags, slow_flags, strict=True):
            assert np.array_equal(np.broadcast_to(f, (BATCH,)), np.broadcast_to(s, (BATCH,)))


@settings(max_examples=15)
@given(_expressions(), _boxes())
def test_kernel_equals_the_interpreter_in_arb(expr: sp.Expr, boxes: Any) -> None:
    program = compile_or_reject([expr, sp.cos(expr) + A])
    (a_lo, a_hi), (b_lo, b_hi) = boxes
    for i in range(0, BATCH, 3):
        inputs = [arb_box(a_lo[i], a_hi[i]), arb_box(b_lo[i], b_hi[i])]
        fast, fast_flags = ic.run(program, ArbIntervals, inputs)
        slow, slow_flags = ic.interpret(program, ArbIntervals, inputs)
        for f, s in zip(fast, slow, strict=True):
            for x, y in ((f.lo, s.lo), (f.hi, s.hi)):
                assert (
                    (x.is_nan() and y.is_nan())
                    or (x == y)
                    or (not x.is_finite() and str(x) == str(y))
                )
        assert fast_flags == slow_flags


@given(_expressions(), st.floats(-4, 4), st.floats(-4, 4), st.floats(0, 2), st.floats(0, 2))
def test_kernel_contains_dense_float_and_mpmath_points(
    expr: sp.Expr, a0: float, b0: float, wa: float, wb: float
) -> None:
    """All points of a batch of sub-boxes in one vectorised kernel call, against two oracles."""
    program = compile_or_reject([expr])
    cuts = np.linspace(0.0, 1.0, BATCH + 1)
    a_lo, a_hi = a0 + wa * cuts[:-1], a0 + wa * cuts[1:]
    b_lo, b_hi = np.full(BATCH, b0), np.full(BATCH, b0 + wb)
    with np.errstate(all="ignore"):
        (enc,), _ = ic.run(program, NumpyIntervals, [Interval(a_lo, a_hi), Interval(b_lo, b_hi)])
    lo, hi = np.broadcast_to(enc.lo, (BATCH,)), np.broadcast_to(enc.hi, (BATCH,))
    rng = np.random.default_rng(7)
    floats = to_numpy([expr], (A, B))
    exact = sp.lambdify([A, B], expr, modules=MPMATH_MODULES)
    for i in range(BATCH):
        pa = np.concatenate([[a_lo[i], a_hi[i]], rng.uniform(a_lo[i], a_hi[i], SAMPLES)])
        pb = np.concatenate([[b_lo[i], b_hi[i]], rng.uniform(b_lo[i], b_hi[i], SAMPLES)])
        with np.errstate(all="ignore"):
            (values,) = floats(pa, pb)
        ok = np.isfinite(values)
        slack = EVAL_ATOL + EVAL_RTOL * np.abs(values[ok])
        assert np.all(values[ok] >= lo[i] - slack) and np.all(values[ok] <= hi[i] + slack)
        with mpmath.workdps(ORACLE_DIGITS):
            for x, y in list(zip(pa, pb, strict=True))[:6]:
                try:
                    v = exact(mpmath.mpf(float(x)), mpmath.mpf(float(y)))
                except (ZeroDivisionError, ValueError):
                    continue
                if isinstance(v, mpmath.mpf) and mpmath.isfinite(v):
                    tol = ORACLE_TOL * (1 + abs(v))
                    assert mpmath.mpf(lo[i]) - tol <= v <= mpmath.mpf(hi[i]) + tol


def test_generated_source_inlines_only_what_the_backend_does_not_override() -> None:
    program = ic.compile_program([sp.sign(A) * B + sp.sin(A) + sp.tan(B / 4)], (A, B))
    plain, _ = kernel_source(program, NumpyIntervals)
    filippov, names = kernel_source(program, FilippovIntervals)
    assert "_op_sign" not in plain and "_op_sign" in filippov  # Filippov's own sign is called
    assert names["_op_sign"] is FilippovIntervals.sign
    assert "_op_sin" not in plain and "_op_tan" in plain  # tan: the backend's own method


def _face_cases() -> list[tuple[Scenario, Any]]:
    base = default_scenario()
    cases = []
    for kind in (LawKind.LOS, LawKind.LOS_MEASURED):
        scenario = Scenario(base.formation, base.leader, base.gains, FollowerLaw(kind))
        cases += [(scenario, m) for m in face_models(kind, True)]
    return cases


FACE_CASES = _face_cases()


@settings(max_examples=25)
@given(st.integers(0, len(FACE_CASES) - 1), st.integers(0, 2**32 - 1))
def test_face_enclosures_equal_the_reference_path_and_contain_dense_margins(
    case: int, seed: int
) -> None:
    scenario, model = FACE_CASES[case]
    programs = me.face_programs(model.split, model.free, scenario.leader.forward_only)
    bounds = np.array(model.bounds(scenario))
    rng = np.random.default_rng(seed)
    d = bounds.shape[0]
    u = rng.uniform(0, 1, size=(BATCH, d))
    width = (bounds[:, 1] - bounds[:, 0]) * rng.choice([1.0, 0.25, 1e-3, 1e-7], size=(BATCH, d))
    lo = bounds[:, 0] + u * (bounds[:, 1] - bounds[:, 0] - width)
    hi = lo + width
    vector = scenario_vector(scenario)
    gains = (scenario.gains.k1, scenario.gains.k2, scenario.leader.u_LM, scenario.leader.w_LM)
    with np.errstate(all="ignore"):
        fast, fast_mid, _ = me.enclose_float_forms(programs, lo, hi, vector, gains)
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(me, "run", ic.interpret)
            reference = dataclasses.replace(programs, combined=None)
            slow, slow_mid, _ = me.enclose_float_forms(reference, lo, hi, vector, gains)
    for f, s in ((fast, slow), (fast_mid, slow_mid)):
        assert _same(f.lo, s.lo) and _same(f.hi, s.hi)
    pts = lo[:, None, :] + rng.uniform(0, 1, size=(BATCH, SAMPLES, d)) * (hi - lo)[:, None, :]
    with np.errstate(all="ignore"):
        parts = model.parts(*(pts[..., j] for j in range(d)), *vector)
        margins = robust_margin(parts, gains[0], gains[1], scenario.leader)
    ok = np.isfinite(margins)
    slack = EVAL_ATOL + EVAL_RTOL * np.abs(margins)
    upper = np.broadcast_to(fast.hi[:, None], margins.shape)
    lower = np.broadcast_to(fast.lo[:, None], margins.shape)
    assert np.all((margins <= upper + slack)[ok]) and np.all((margins >= lower - slack)[ok])


def test_arb_upper_without_natural_first_is_never_looser() -> None:
    """The re-check's shortcut (skip the natural form) returns a bound <= the natural one."""
    scenario = default_scenario()
    model = face_models(scenario.law.kind, True)[0]
    programs = me.face_programs(model.split, model.free, False)
    bounds = np.array(model.bounds(scenario))
    vector = scenario_vector(scenario)
    gains = (scenario.gains.k1, scenario.gains.k2, scenario.leader.u_LM, scenario.leader.w_LM)
    rng = np.random.default_rng(3)
    for _ in range(6):
        lo = bounds[:, 0] + rng.uniform(0, 0.8, 2) * (bounds[:, 1] - bounds[:, 0])
        hi = lo + 0.1 * (bounds[:, 1] - bounds[:, 0])
        box = (lo.tolist(), hi.tolist())
        natural = me.arb_upper(programs, *box, vector, gains, accept=0.0)
        full = me.arb_upper(programs, *box, vector, gains, accept=0.0, natural_first=False)
        assert full <= natural or not natural.is_finite()
        (enc, _) = me.enclose_float(programs, lo[None, :], hi[None, :], vector, gains)
        assert float(full.upper()) >= float(enc.lo[0])  # an upper bound is above the lower one


def test_arb_kernel_multiplies_every_sign_case_as_the_backend() -> None:
    """The inline mul of the arb kernel (viscert.arithmetic.arb_kernel) against ArbIntervals.mul
    on every sign case of both operands: positive, negative, across 0, touching 0, points."""
    program = ic.compile_program([A * B, A * A * B], (A, B))
    cases = [(1.0, 2.0), (-2.0, -1.0), (-1.0, 3.0), (0.0, 2.0), (-2.0, 0.0), (0.0, 0.0), (1.5, 1.5)]
    cases += [(-1.5, -1.5), (-np.inf, 1.0), (2.0, np.inf)]
    for a_lo, a_hi in cases:
        for b_lo, b_hi in cases:
            a = arb_box(a_lo, a_hi) if a_lo != a_hi else arb_point(a_lo)
            b = arb_box(b_lo, b_hi) if b_lo != b_hi else arb_point(b_lo)
            fast, _ = ic.run(program, ArbIntervals, [a, b])
            slow, _ = ic.interpret(program, ArbIntervals, [a, b])
            for f, s in zip(fast, slow, strict=True):
                for x, y in ((f.lo, s.lo), (f.hi, s.hi)):
                    assert (x.is_nan() and y.is_nan()) or x == y or str(x) == str(y), (a, b)


def _exact(end: Any) -> Fraction:
    """An exact arb endpoint (radius 0) as a rational."""
    assert end.rad() == 0
    mantissa, exponent = end.man_exp()
    return Fraction(int(mantissa)) * Fraction(2) ** int(exponent)


def test_arb_mul_is_the_exact_corner_hull_in_every_sign_case() -> None:
    """ArbIntervals.mul (its one-sided and across-0 shortcuts included) against the exact hull of
    the four corner products (rationals): it contains it and is within arb's rounding of it."""
    cases = [(1.0, 2.0), (-2.0, -1.0), (-1.0, 3.0), (-3.0, 1.0), (0.0, 2.0), (-2.0, 0.0)]
    cases += [(0.0, 0.0), (1.5, 1.5), (-0.1, 0.3), (1e-3, 7.0), (-5.0, -1e-3)]
    for a_lo, a_hi in cases:
        for b_lo, b_hi in cases:
            a = arb_box(a_lo, a_hi) if a_lo != a_hi else arb_point(a_lo)
            b = arb_box(b_lo, b_hi) if b_lo != b_hi else arb_point(b_lo)
            out = ArbIntervals.mul(a, b)
            corners = [Fraction(x) * Fraction(y) for x in (a_lo, a_hi) for y in (b_lo, b_hi)]
            low, high = min(corners), max(corners)
            got_lo, got_hi = (_exact(end) for end in (out.lo, out.hi))
            assert got_lo <= low and got_hi >= high, (a, b)
            tight = Fraction(1, 2**50) * (1 + abs(low) + abs(high))
            assert low - got_lo <= tight and got_hi - high <= tight, (a, b)
