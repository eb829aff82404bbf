"""Interval arithmetic and its code generator: enclosures contain dense evaluations.

Oracles: exact rational arithmetic (fractions) for the IEEE operations, dense float
evaluation of the same sympy tree (viscert.models.codegen.to_numpy) for random expressions and
for the model's own face parts, and python-flint arb for rounding-sensitive points.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any, cast

import numpy as np
import sympy as sp
from flint import arb, ctx
from hypothesis import given, reject, settings
from hypothesis import strategies as st
from viscert.arithmetic.arb import ArbInterval, ArbIntervals, arb_box, arb_point
from viscert.arithmetic.interval import Interval, NumpyIntervals, point
from viscert.arithmetic.interval_codegen import IntervalBackend, compile_program, run
from viscert.models import symbols as s
from viscert.models.codegen import to_numpy
from viscert.models.numeric import FaceModel, face_models, scenario_vector
from viscert.models.parameters import FollowerLaw, LawKind, Scenario, default_scenario

#: Slack for float evaluations that associate operations differently from the program.
EVAL_RTOL = 1e-9
EVAL_ATOL = 1e-12
#: Bits of the arb oracle at knife-edge points.
ORACLE_PRECISION = 200
#: Points per box of the dense evaluation.
SAMPLES = 64

A, B = sp.symbols("a b", real=True)
finite_floats = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)

#: The class itself is the backend (static methods); its `const = staticmethod(...)` attribute
#: does not match IntervalBackend's protocol for pyright, though it does at run time.
NUMPY_BACKEND = cast(IntervalBackend, NumpyIntervals)


def _exact(x: float) -> Fraction:
    return Fraction(x)


@given(finite_floats, finite_floats, finite_floats, finite_floats)
def test_arithmetic_encloses_the_exact_rational_result(
    a: float, b: float, c: float, d: float
) -> None:
    """add, mul and recip contain the exact results of their float operands."""
    x, y = Interval(np.array([min(a, b)]), np.array([max(a, b)])), point(np.array([c]))
    for lo, hi, exact in (
        (*NumpyIntervals.add(x, y), _exact(min(a, b)) + _exact(c)),
        (*NumpyIntervals.mul(x, y), _exact(max(a, b)) * _exact(c)),
    ):
        assert _exact(float(lo[0])) <= exact <= _exact(float(hi[0]))
    if d != 0.0:
        lo, hi = NumpyIntervals.recip(point(np.array([d])))
        assert _exact(float(lo[0])) <= 1 / _exact(d) <= _exact(float(hi[0]))


def _fraction(value: arb) -> Fraction:
    """The exact rational value of an exact arb number."""
    assert value.is_exact()
    mantissa, exponent = value.mid().man_exp()
    return Fraction(int(mantissa)) * Fraction(2) ** int(exponent)


@given(finite_floats, finite_floats, finite_floats, finite_floats)
def test_arb_arithmetic_encloses_the_exact_rational_result(
    a: float, b: float, c: float, d: float
) -> None:
    """The arb backend's endpoints bracket the exact results (not just to 1e-9)."""
    x, y = ArbInterval(arb(min(a, b)), arb(max(a, b))), arb_point(c)
    fa, fb, fc = _exact(min(a, b)), _exact(max(a, b)), _exact(c)
    products = [fa * fc, fb * fc]
    for out, lo_exact, hi_exact in (
        (ArbIntervals.add(x, y), fa + fc, fb + fc),
        (ArbIntervals.mul(x, y), min(products), max(products)),
        (ArbIntervals.pow_int(x, 3), fa**3, fb**3),
    ):
        assert _fraction(out.lo) <= lo_exact and hi_exact <= _fraction(out.hi)
    if d != 0.0:
        out = ArbIntervals.recip(arb_point(d))
        assert _fraction(out.lo) <= 1 / _exact(d) <= _fraction(out.hi)


def _leaf() -> st.SearchStrategy[sp.Expr]:
    return st.sampled_from([A, B, sp.Integer(2), sp.Rational(1, 3), sp.pi, A + B])


def _expressions() -> st.SearchStrategy[sp.Expr]:
    unary = [
        sp.sin,
        sp.cos,
        sp.Abs,
        sp.sign,
        s.wrap,
        lambda e: sp.sqrt(sp.Abs(e)),
        lambda e: e**2,
        lambda e: e**3,
        lambda e: -e,
        lambda e: sp.tan(e / 4),
    ]
    binary = [
        lambda p, q: p + q,
        lambda p, q: p * q,
        lambda p, q: p - q,
        sp.atan2,
        lambda p, q: p / (1 + q**2),
    ]

    def extend(children: st.SearchStrategy[sp.Expr]) -> st.SearchStrategy[sp.Expr]:
        return st.one_of(
            st.builds(lambda f, e: f(e), st.sampled_from(unary), children),
            st.builds(lambda f, p, q: f(p, q), st.sampled_from(binary), children, children),
        )

    return st.recursive(_leaf(), extend, max_leaves=8)


def compile_or_reject(exprs: list[sp.Expr]) -> Any:
    """The program of a random tree; a tree the compiler refuses (nested square roots make
    sympy write |a|**(1/4), an exponent the interval code rejects rather than guesses) is
    not an example."""
    try:
        return compile_program(exprs, (A, B))
    except NotImplementedError:
        reject()


def _box(draw_lo: float, width: float) -> tuple[float, float]:
    return draw_lo, draw_lo + width


@given(_expressions(), st.floats(-4, 4), st.floats(-4, 4), st.floats(0, 2), st.floats(0, 2))
def test_random_trees_enclose_dense_float_evaluations(
    expr: sp.Expr, a0: float, b0: float, wa: float, wb: float
) -> None:
    """numpy intervals and arb intervals of a random tree contain its float values."""
    program = compile_or_reject([expr])
    (a_lo, a_hi), (b_lo, b_hi) = _box(a0, wa), _box(b0, wb)
    (enc,), _ = run(
        program,
        NUMPY_BACKEND,
        [Interval(np.array(a_lo), np.array(a_hi)), Interval(np.array(b_lo), np.array(b_hi))],
    )
    (ball,), _ = run(program, ArbIntervals, [arb_box(a_lo, a_hi), arb_box(b_lo, b_hi)])
    rng = np.random.default_rng(0)
    pa = np.concatenate([[a_lo, a_hi], rng.uniform(a_lo, a_hi, SAMPLES)])
    pb = np.concatenate([[b_lo, b_hi], rng.uniform(b_lo, b_hi, SAMPLES)])
    with np.errstate(all="ignore"):
        (values,) = to_numpy([expr], (A, B))(pa, pb)
    values = values[np.isfinite(values)]
    slack = EVAL_ATOL + EVAL_RTOL * np.abs(values)
    assert np.all(values >= float(enc.lo) - slack) and np.all(values <= float(enc.hi) + slack)
    b_lo_f, b_hi_f = float(ball.lo), float(ball.hi)
    assert np.all(values >= b_lo_f - slack) and np.all(values <= b_hi_f + slack)


def _face_cases() -> list[tuple[Scenario, FaceModel]]:
    base = default_scenario()
    cases = []
    for kind in (LawKind.LOS, LawKind.LOS_MEASURED):
        scenario = Scenario(base.formation, base.leader, base.gains, FollowerLaw(kind))
        cases += [(scenario, m) for m in face_models(kind, True)[:4]]
    return cases


FACE_CASES = _face_cases()


@settings(max_examples=20)
@given(
    st.integers(0, len(FACE_CASES) - 1),
    st.floats(0, 1),
    st.floats(0, 1),
    st.floats(1e-6, 0.5),
    st.floats(1e-6, 0.5),
)
def test_face_parts_enclose_dense_float_evaluations(
    case: int, u: float, v: float, wu: float, wv: float
) -> None:
    """The generated interval form of each affine part contains the numpy form's values."""
    scenario, model = FACE_CASES[case]
    bounds = np.array(model.bounds(scenario))
    lo = bounds[:, 0] + np.array([u, v]) * (bounds[:, 1] - bounds[:, 0]) * (1 - np.array([wu, wv]))
    hi = lo + np.array([wu, wv]) * (bounds[:, 1] - bounds[:, 0])
    program = compile_program(model.split.parts(), model.args)
    consts = scenario_vector(scenario)
    enc, _ = run(
        program,
        NUMPY_BACKEND,
        [Interval(lo[j], hi[j]) for j in range(2)] + [point(c) for c in consts],
    )
    rng = np.random.default_rng(1)
    pts = rng.uniform(lo, hi, size=(SAMPLES, 2))
    values = model.parts(pts[:, 0], pts[:, 1], *consts)
    balls, _ = run(
        program,
        ArbIntervals,
        [arb_box(lo[j], hi[j]) for j in range(2)] + [arb_point(c) for c in consts],
    )
    for part, box, ball in zip(values, enc, balls, strict=True):
        slack = EVAL_ATOL + EVAL_RTOL * np.abs(part)
        assert np.all(part >= box.lo - slack) and np.all(part <= box.hi + slack)
        assert np.all(part >= float(ball.lo) - slack) and np.all(part <= float(ball.hi) + slack)


def _knife_edges(pi_f: float) -> dict[str, tuple[Interval, arb]]:
    """(numpy enclosure, sharp arb value) at points where float evaluation is delicate."""
    return {
        "sin(pi_f) > 0": (NumpyIntervals.sin(point(np.array(pi_f))), arb(pi_f).sin()),
        "cos(pi_f/2) > 0": (NumpyIntervals.cos(point(np.array(pi_f / 2))), arb(pi_f / 2).cos()),
        "tan(pi_f/2)": (NumpyIntervals.tan(point(np.array(pi_f / 2))), arb(pi_f / 2).tan()),
        "sqrt(2)": (NumpyIntervals.sqrt(point(np.array(2.0))), arb(2).sqrt()),
        "x^3 at 1/3": (NumpyIntervals.pow_int(point(np.array(1 / 3)), 3), arb(1 / 3) ** 3),
    }


def test_rounding_sensitive_points_are_enclosed_exactly() -> None:
    """Degenerate boxes where float evaluation sits on a knife edge; checked with arb."""
    pi_f = math.pi  # below the real pi
    with ctx.workprec(ORACLE_PRECISION):
        cases = _knife_edges(pi_f)
    for name, (enc, ball) in cases.items():
        assert arb(float(enc.lo)) <= ball.lower() and ball.upper() <= arb(float(enc.hi)), name
        assert ball.rad() < arb(1e-30) * abs(ball).upper(), name  # the oracle is sharp
    # atan2 on the cut: atan2(0, -1) = +pi; a -0.0 must not turn it into -pi.
    (enc, _) = NumpyIntervals.atan2(point(np.array(-0.0)), point(np.array(-1.0)))
    assert float(enc.lo) <= math.pi <= float(enc.hi) and float(enc.lo) > 0
    # wrap is the identity at float pi (< real pi) and maps 3.2 to 3.2 - 2 pi.
    (w, inside) = NumpyIntervals.wrap(point(np.array(pi_f)))
    assert bool(inside) and float(w.lo) == pi_f == float(w.hi)
    (w, inside) = NumpyIntervals.wrap(point(np.array(3.2)))
    true = arb(3.2) - 2 * arb.pi()
    assert bool(inside) and arb(float(w.lo)) <= true.lower() and true.upper() <= arb(float(w.hi))
    (w, inside) = NumpyIntervals.wrap(Interval(np.array(3.0), np.array(3.3)))
    assert not bool(inside) and float(w.lo) <= -math.pi and float(w.hi) >= math.pi


def test_switching_nodes_report_where_they_switch() -> None:
    """sign across 0 is [-1, 1] and not smooth; division across 0 is unbounded."""
    (value, smooth) = NumpyIntervals.sign(Interval(np.array([-1.0, 0.5]), np.array([1.0, 2.0])))
    assert list(value.lo) == [-1.0, 1.0] and list(value.hi) == [1.0, 1.0]
    assert list(smooth) == [False, True]
    r = NumpyIntervals.recip(Interval(np.array([-1.0, 0.0]), np.array([1.0, 2.0])))
    assert r.lo[0] == -math.inf and r.hi[0] == math.inf
    assert r.lo[1] <= 0.5 and r.hi[1] == math.inf
    even = NumpyIntervals.pow_int(Interval(np.array(-2.0), np.array(1.0)), 2)
    assert float(even.lo) == 0.0 and 4.0 <= float(even.hi) <= np.nextafter(4.0, 5.0) * 1.000001
