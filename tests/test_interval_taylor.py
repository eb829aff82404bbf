"""The second-order (Taylor) form of the margin enclosure, tried to break.

viscert.invariance.margin_enclosure intersects the natural and mean-value forms with a
second-order form m(c) + g(c)(X - c) + ½ (X - c)ᵀ H(X) (X - c), used only where the margin is
C^2 on the box (smooth parts, and b_u, b_w of one strict sign or identically 0). Here, on every
face of both line-of-sight laws, random boxes from the whole face down to thin slivers:

* the second-order form alone (where it is declared valid) contains the robust margin at
  dense independent points, in float64 (stacked and one-box paths, bit for bit equal) and
  in arb;
* it is never declared valid on a box where a leader coefficient changes sign;
* a box in which the margin is > 0 somewhere (the side faces of issue 13's scenario under
  ``los-measured``, refuted there) is never proved, by the float search or by arb.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from flint import ctx
from test_interval import EVAL_ATOL, EVAL_RTOL
from viscert.arithmetic.arb import ARB_PRECISION, arb_box, arb_point
from viscert.arithmetic.interval import Interval, NumpyIntervals, point
from viscert.arithmetic.interval_codegen import run
from viscert.invariance import margin_enclosure as me
from viscert.invariance.robust import robust_margin
from viscert.models.numeric import face_models, scenario_vector
from viscert.models.numeric_forms import FaceModel
from viscert.models.parameters import LawKind, Scenario, default_scenario

#: Random boxes per face and case, and dense points per box.
BOXES = 40
SAMPLES = 64
#: Box sides, as fractions of the face's extent (whole face to thin slivers).
FRACTIONS = (1.0, 0.3, 0.05, 1e-3, 1e-6)
#: Issue 13's scenario (the law is set per case); the side faces are refuted under los-measured.
ISSUE = {"alpha": math.radians(30.0), "L_s": 5.0, "r_d": 2.0, "r_0": 0.25}
ISSUE |= {"u_LM": 1.0, "w_LM": 0.5, "k1": 3.0, "k2": 2.0}


def _scenario(law: LawKind, *, issue: bool, forward_only: bool = False) -> Scenario:
    fields = {**default_scenario().to_dict(), "law": law.value, "forward_only": forward_only}
    return Scenario.from_dict({**fields, **(ISSUE if issue else {})})


def _cases() -> list[tuple[Scenario, int]]:
    cases = []
    for law in (LawKind.LOS, LawKind.LOS_MEASURED):
        for issue, forward_only in ((False, False), (True, False), (True, True)):
            scenario = _scenario(law, issue=issue, forward_only=forward_only)
            cases += [(scenario, i) for i in range(len(face_models(law, True)))]
    return cases


CASES = _cases()


def _gains(scenario: Scenario) -> tuple[float, float, float, float]:
    leader = scenario.leader
    return (scenario.gains.k1, scenario.gains.k2, leader.u_LM, leader.w_LM)


def _random_boxes(bounds: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    d = bounds.shape[0]
    extent = bounds[:, 1] - bounds[:, 0]
    width = extent * rng.choice(FRACTIONS, size=(BOXES, d))
    lo = bounds[:, 0] + rng.uniform(0, 1, size=(BOXES, d)) * (extent - width)
    return lo, lo + width


def _dense(
    model: FaceModel, scenario: Scenario, lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """The float margin at dense points of every box (its corners included), per box."""
    d = lo.shape[1]
    u = rng.uniform(0, 1, size=(lo.shape[0], SAMPLES, d))
    u[:, : 2**d] = [[(c >> j) & 1 for j in range(d)] for c in range(2**d)]
    pts = lo[:, None, :] + u * (hi - lo)[:, None, :]
    with np.errstate(all="ignore"):
        parts = model.parts(*(pts[..., j] for j in range(d)), *scenario_vector(scenario))
        k1, k2, _, _ = _gains(scenario)
        return robust_margin(parts, k1, k2, scenario.leader)


@pytest.mark.parametrize("case", range(len(CASES)))
def test_second_order_form_contains_dense_margins(case: int) -> None:
    scenario, index = CASES[case]
    model = face_models(scenario.law.kind, True)[index]
    programs = me.model_programs(model, scenario.leader.forward_only)
    assert programs.taylor is not None and programs.fused is not None
    rng = np.random.default_rng(case)
    lo, hi = _random_boxes(np.array(model.bounds(scenario)), rng)
    mid = 0.5 * (lo + hi)
    vector, gains = scenario_vector(scenario), _gains(scenario)
    with np.errstate(all="ignore"):
        stacked = me._enclose_stacked(
            programs, lo, hi, mid, [point(v) for v in vector], [point(g) for g in gains]
        )
        small = me._enclose_small(programs, lo, hi, mid, vector, gains)
    taylor, valid = stacked[5], np.broadcast_to(stacked[6], (BOXES,))
    for a, b in ((taylor.lo, small[5].lo), (taylor.hi, small[5].hi)):
        np.testing.assert_array_equal(np.broadcast_to(a, (BOXES,)), b)
    np.testing.assert_array_equal(valid, small[6])
    margins = _dense(model, scenario, lo, hi, rng)
    slack = EVAL_ATOL + EVAL_RTOL * np.abs(margins)
    ok = np.isfinite(margins) & valid[:, None]
    upper = np.broadcast_to(np.broadcast_to(taylor.hi, (BOXES,))[:, None], margins.shape)
    lower = np.broadcast_to(np.broadcast_to(taylor.lo, (BOXES,))[:, None], margins.shape)
    assert np.all((margins <= upper + slack)[ok]) and np.all((margins >= lower - slack)[ok])
    # the same form in arb, on a few boxes where it is valid
    with ctx.workprec(ARB_PRECISION):
        consts = [arb_point(v) for v in vector]
        weights = [arb_point(g) for g in gains]
        for i in np.flatnonzero(valid)[:6]:
            box = [arb_box(a, b) for a, b in zip(lo[i], hi[i], strict=True)]
            centre = [arb_point(c) for c in mid[i]]
            out = me._enclose_arb_combined(programs, box, centre, consts, weights)
            assert out[6], "arb must find the second-order form valid where floats do"
            top, bottom = float(out[5].hi), float(out[5].lo)
            finite = np.isfinite(margins[i])
            assert np.all((margins[i] <= top + slack[i])[finite])
            assert np.all((margins[i] >= bottom - slack[i])[finite])
    if model.name == "front":
        assert np.any(valid), "the form should be valid on some boxes of the front face"


@pytest.mark.parametrize("law", [LawKind.LOS, LawKind.LOS_MEASURED])
def test_second_order_form_is_refused_where_a_leader_term_changes_sign(law: LawKind) -> None:
    scenario = _scenario(law, issue=True)
    vector, gains = scenario_vector(scenario), _gains(scenario)
    for model in face_models(law, True):
        programs = me.model_programs(model, False)
        lo, hi = _random_boxes(np.array(model.bounds(scenario)), np.random.default_rng(7))
        with np.errstate(all="ignore"):
            out = me._enclose_stacked(
                programs,
                lo,
                hi,
                0.5 * (lo + hi),
                [point(v) for v in vector],
                [point(g) for g in gains],
            )
            box = [Interval(lo[:, j], hi[:, j]) for j in range(lo.shape[1])]
            parts, _ = run(programs.parts, NumpyIntervals, [*box, *map(point, vector)])
        valid = np.broadcast_to(out[6], (BOXES,))
        for b in parts[-2:]:
            b_lo, b_hi = np.broadcast_to(b.lo, (BOXES,)), np.broadcast_to(b.hi, (BOXES,))
            # changes sign, or touches 0 without being identically 0, on the box
            across = (b_lo <= 0.0) & (b_hi >= 0.0) & ~((b_lo == 0.0) & (b_hi == 0.0))
            assert not np.any(valid & across), model.name


@pytest.mark.parametrize("name", ["side+", "side-", "corner+front:h1"])
def test_box_with_positive_margin_is_never_proved(name: str) -> None:
    """Boxes around points where the margin is > 0 (these faces are refuted): the float upper
    bound stays >= the sampled value and arb never proves the box, with either form first."""
    scenario = _scenario(LawKind.LOS_MEASURED, issue=True)
    model = next(m for m in face_models(LawKind.LOS_MEASURED, True) if m.name == name)
    programs = me.model_programs(model, False)
    bounds = np.array(model.bounds(scenario))
    rng = np.random.default_rng(11)
    lo, hi = _random_boxes(bounds, rng)
    margins = _dense(model, scenario, lo, hi, rng)
    worst = np.max(np.where(np.isfinite(margins), margins, -np.inf), axis=1)
    positive = np.flatnonzero(worst > 0.0)
    assert positive.size >= 3, "the sample must find boxes with a positive margin"
    vector, gains = scenario_vector(scenario), _gains(scenario)
    with np.errstate(all="ignore"):
        enclosure, _ = me.enclose_float(programs, lo[positive], hi[positive], vector, gains)
    assert np.all(enclosure.hi >= worst[positive] - EVAL_ATOL - EVAL_RTOL * worst[positive])
    for i in positive[:8]:
        for first in (True, False):
            bound = me.arb_upper(
                programs,
                lo[i].tolist(),
                hi[i].tolist(),
                vector,
                gains,
                accept=0.0,
                natural_first=first,
            )
            assert not bound < 0, (name, lo[i], hi[i])
