"""The one-box float kernels (viscert.arithmetic.interval_scalar) against the interpreter.

Trying to break them: for random trees (every operation the code generator emits) on boxes
with hostile ends (0, -0.0, +-inf, pi/2, pi, 1e300), each box's float enclosures and smooth
flags must equal the numpy interpreter's bit for bit, signs of zeros included; the branch and
bound's small-batch pass (``margin_enclosure._enclose_small``) must equal the stacked numpy
pass on every face of both line-of-sight laws and of the fixed law, for 1..SCALAR_ROWS boxes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from test_interval import _expressions, compile_or_reject
from test_interval_kernel import FACE_CASES, SPECIAL, _same
from viscert.arithmetic import interval_codegen as ic
from viscert.arithmetic.interval import Interval, NumpyIntervals, point
from viscert.arithmetic.interval_kernel import one_box
from viscert.arithmetic.interval_scalar import SCALAR_ROWS
from viscert.invariance import margin_enclosure as me
from viscert.models.numeric import face_models, scenario_vector
from viscert.models.parameters import FollowerLaw, LawKind, Scenario, default_scenario

A, B = sp.symbols("a b", real=True)
#: Boxes per random example.
BOXES = 10


@st.composite
def _box(draw: Any) -> tuple[float, float]:
    ends = st.one_of(st.floats(-6, 6), st.sampled_from(SPECIAL))
    a, b = draw(ends), draw(ends)
    if draw(st.booleans()):
        b = a + draw(st.sampled_from([0.0, 1e-12, 1e-3, 0.5]))
    return min(a, b), max(a, b)


@settings(max_examples=150)
@given(_expressions(), _expressions(), st.lists(st.tuples(_box(), _box()), min_size=BOXES))
def test_one_box_equals_the_interpreter_bit_for_bit(e1: sp.Expr, e2: sp.Expr, boxes: Any) -> None:
    program = compile_or_reject([e1, e2, e1 * e2, sp.sin(e1) + sp.cos(e2)])
    fn = one_box(program)
    for (a_lo, a_hi), (b_lo, b_hi) in boxes:
        got = fn(a_lo, a_hi, b_lo, b_hi)
        inputs = [Interval(np.array([a_lo]), np.array([a_hi]))]
        inputs.append(Interval(np.array([b_lo]), np.array([b_hi])))
        with np.errstate(all="ignore"):
            want, flags = ic.interpret(program, NumpyIntervals, inputs)
        n = len(program.outputs)
        for k, w in enumerate(want):
            assert _same(got[2 * k], w.lo) and _same(got[2 * k + 1], w.hi), (k, a_lo, a_hi)
        for k, f in enumerate(flags):
            assert bool(got[2 * n + k]) == bool(np.ravel(f)[0])


def test_one_box_is_built_once_per_program() -> None:
    program = ic.compile_program([sp.sin(A) * B], (A, B))
    assert one_box(program) is one_box(program)
    lo, hi, smooth = one_box(program)(0.0, 1.0, -2.0, 3.0)
    assert lo <= -2.0 * math.sin(1.0) and hi >= 3.0 * math.sin(1.0) and smooth


def _all_face_cases() -> list[tuple[Scenario, Any]]:
    base = default_scenario()
    fixed = Scenario(base.formation, base.leader, base.gains, FollowerLaw(LawKind.FIXED))
    return FACE_CASES + [(fixed, m) for m in face_models(LawKind.FIXED, True)]


CASES = _all_face_cases()


@settings(max_examples=40)
@given(
    st.integers(0, len(CASES) - 1),
    st.integers(1, SCALAR_ROWS),
    st.integers(0, 2**32 - 1),
)
def test_small_batches_equal_the_stacked_numpy_pass(case: int, n: int, seed: int) -> None:
    scenario, model = CASES[case]
    programs = me.face_programs(model.split, model.free, scenario.leader.forward_only)
    if programs.combined is None:
        return  # no gradients: the small path is never taken
    bounds = np.array(model.bounds(scenario))
    rng = np.random.default_rng(seed)
    d = bounds.shape[0]
    u = rng.uniform(0, 1, size=(n, d))
    width = (bounds[:, 1] - bounds[:, 0]) * rng.choice([1.0, 0.25, 1e-3, 0.0], size=(n, d))
    lo = bounds[:, 0] + u * (bounds[:, 1] - bounds[:, 0] - width)
    hi = lo + width
    mid = 0.5 * (lo + hi)
    vector = scenario_vector(scenario)
    gains = (scenario.gains.k1, scenario.gains.k2, scenario.leader.u_LM, scenario.leader.w_LM)
    small = me._enclose_small(programs, lo, hi, mid, vector, gains)
    with np.errstate(all="ignore"):
        stacked = me._enclose_stacked(
            programs, lo, hi, mid, [point(v) for v in vector], [point(g) for g in gains]
        )
    for s, t in ((small[0], stacked[0]), (small[1], stacked[1]), (small[4], stacked[4])):
        assert _same(s.lo, t.lo) and _same(s.hi, t.hi)
    for s, t in zip(small[2], stacked[2], strict=True):
        assert _same(s.lo, t.lo) and _same(s.hi, t.hi)
    assert np.array_equal(small[3], np.broadcast_to(stacked[3], (n,)))


def test_signed_zeros_follow_numpy() -> None:
    """Ties between -0.0 and 0.0 go as numpy's minimum/maximum send them (the second operand),
    and abs, even powers and sign see the zeros as numpy does."""
    program = ic.compile_program(
        [sp.Max(A, B), sp.Min(A, B), sp.Abs(A), A**2, A**3, sp.sign(B), A * B], (A, B)
    )
    fn = one_box(program)
    zeros = [(-0.0, -0.0), (0.0, 0.0), (-0.0, 0.0), (0.0, 1.0), (-1.0, -0.0), (-0.0, 2.0)]
    for a_lo, a_hi in zeros:
        for b_lo, b_hi in zeros:
            got = fn(a_lo, a_hi, b_lo, b_hi)
            inputs = [Interval(np.array([a_lo]), np.array([a_hi]))]
            inputs.append(Interval(np.array([b_lo]), np.array([b_hi])))
            with np.errstate(all="ignore"):
                want, _ = ic.interpret(program, NumpyIntervals, inputs)
            for k, w in enumerate(want):
                assert _same(got[2 * k], w.lo) and _same(got[2 * k + 1], w.hi), (k, a_lo, b_lo)
