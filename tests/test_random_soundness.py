"""Random scenarios against the interval certificate and its enclosures, tried to break.

The fixed-scenario tests (test_interval_taylor, test_interval_kernel, test_footprint) check
the enclosures and certificates on the scenarios they were written for. Here the scenarios
are drawn at random (alpha 10-60 deg, L_s 2-10, r_0, r_d in range, k1, k2 0.1-10, both
line-of-sight laws, forward only or not), and hdot is evaluated independently of the
enclosure's code: the face's parts at dense points and at every corner of the leader box, in
an explicit loop (not :func:`viscert.invariance.robust.robust_margin`).

* A certified scenario's face margins bound the dense maximum of hdot; a refuted one's
  counterexample is an admissible leader input at a face point where hdot > 0. The leader
  bounds are shrunk from refuted towards certified, so the margins are near 0 and the search
  splits long enough for the second-order form to join (after SECOND_ORDER_AFTER boxes).
* The float and arb enclosures (second-order form, arb's two-product multiplication and the
  linked programs included) contain hdot at dense points of boxes from the whole face down to
  slivers, half of them around each face's dense argmax (where the first-order forms
  overestimate most), half anywhere. Dropping the second-order form's Hessian term, or
  flipping its sign, makes this test fail; the certificate test alone does not see either
  (the margin tolerance hides them), which is why both exist.
"""

from __future__ import annotations

import math

import numpy as np
from test_interval import EVAL_ATOL, EVAL_RTOL
from viscert.arithmetic.interval_scalar import SCALAR_ROWS
from viscert.invariance import margin_enclosure as me
from viscert.invariance.branch_and_bound import SECOND_ORDER_AFTER
from viscert.invariance.certificate import Certificate, Verdict
from viscert.invariance.certify import certify
from viscert.models.errors import ParameterError
from viscert.models.numeric import face_models, scenario_vector
from viscert.models.numeric_forms import FaceModel
from viscert.models.parameters import Scenario, default_scenario

#: Scenarios certified, scenarios whose enclosures are checked, and the factor the leader
#: bounds shrink by after a refutation.
SCENARIOS, ENCLOSED = 4, 12
SHRINK = 0.6
#: Dense points per free coordinate of a face (2-D faces: a grid, plus random points).
GRID_1D, GRID_2D, RANDOM_2D = 129, 41, 1000
#: Boxes per face (> SCALAR_ROWS: the stacked path, then by SCALAR_ROWS: the one-box path) and
#: points per box of the enclosure test; box sides as fractions of the face.
BOXES, SAMPLES = 16, 64
FRACTIONS = (1.0, 0.3, 0.05, 1e-2, 1e-3, 1e-5)


def _random_scenario(rng: np.random.Generator) -> Scenario | None:
    """A scenario drawn in the ranges of the module docstring (None: out of range)."""
    L_s, r_0 = rng.uniform(2.0, 10.0), rng.uniform(0.05, 0.4)
    alpha = math.radians(rng.uniform(10.0, 60.0))
    fields = default_scenario().to_dict() | {
        "law": str(rng.choice(["los", "los-measured"])),
        "forward_only": bool(rng.integers(2)),
        "alpha": alpha,
        "L_s": L_s,
        "r_0": r_0,
        "r_d": rng.uniform(2.0 * r_0, 0.95 * L_s * math.cos(alpha)),
        "u_LM": rng.uniform(0.02, 1.0),
        "w_LM": rng.uniform(0.02, 0.6),
        "k1": math.exp(rng.uniform(math.log(0.1), math.log(10.0))),
        "k2": math.exp(rng.uniform(math.log(0.1), math.log(10.0))),
    }
    try:
        return Scenario.from_dict(fields)
    except ParameterError:
        return None


def _shrunk(scenario: Scenario, factor: float) -> Scenario:
    leader = scenario.leader
    return Scenario.from_dict(
        scenario.to_dict() | {"u_LM": leader.u_LM * factor, "w_LM": leader.w_LM * factor}
    )


def _hdot(model: FaceModel, scenario: Scenario, pts: np.ndarray) -> np.ndarray:
    """max over the leader box's corners of hdot = c0 + k1 c1 + k2 c2 + u_L b_u + w_L b_w at
    face points ``pts`` (..., d); NaN/inf where the parts are singular."""
    d = pts.shape[-1]
    leader, gains = scenario.leader, scenario.gains
    with np.errstate(all="ignore"):
        parts = model.parts(*(pts[..., j] for j in range(d)), *scenario_vector(scenario))
        c0, c1, c2, b_u, b_w = (
            np.broadcast_to(np.asarray(p, float), pts.shape[:-1]) for p in parts
        )
        worst = np.full(pts.shape[:-1], -np.inf)
        for u_L in leader.u_L_interval:
            for w_L in (-leader.w_LM, leader.w_LM):
                hdot = c0 + gains.k1 * c1 + gains.k2 * c2 + u_L * b_u + w_L * b_w
                worst = np.maximum(worst, hdot)
    return worst


def _dense_points(bounds: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    d = bounds.shape[0]
    if d == 1:
        return np.linspace(bounds[0, 0], bounds[0, 1], GRID_1D)[:, None]
    axes = np.meshgrid(*(np.linspace(lo, hi, GRID_2D) for lo, hi in bounds))
    grid = np.stack([a.ravel() for a in axes], axis=1)
    extent = bounds[:, 1] - bounds[:, 0]
    return np.concatenate([grid, bounds[:, 0] + rng.uniform(size=(RANDOM_2D, d)) * extent])


def _slack(values: np.ndarray | float) -> np.ndarray | float:
    return EVAL_ATOL + EVAL_RTOL * np.abs(values)


def _check_counterexample(cert: Certificate) -> None:
    """A refutation's face point and leader input: admissible, and hdot > 0 there (floats)."""
    scenario, cex = cert.scenario, cert.counterexample
    assert cex is not None and cex.hdot_lower is not None and cex.hdot_lower > 0.0
    model = next(m for m in face_models(scenario.law.kind, True) if m.name == cex.face)
    assert tuple(name for name, _ in cex.face_point) == model.free_names
    point = np.array([[value] for _, value in cex.face_point])
    (u_L, w_L), leader, gains = cex.v_L, scenario.leader, scenario.gains
    assert leader.u_L_interval[0] <= u_L <= leader.u_L_interval[1] and abs(w_L) <= leader.w_LM
    c0, c1, c2, b_u, b_w = (
        float(np.asarray(p).item()) for p in model.parts(*point, *scenario_vector(scenario))
    )
    hdot = c0 + gains.k1 * c1 + gains.k2 * c2 + u_L * b_u + w_L * b_w
    assert hdot > -_slack(hdot), (scenario.to_dict(), cex.face)


def test_certified_random_scenarios_bound_the_dense_hdot() -> None:
    rng = np.random.default_rng(2026)
    certified = long_faces = 0
    while certified < SCENARIOS:
        scenario = _random_scenario(rng)
        if scenario is None:
            continue
        cert = certify(scenario, method="interval")
        factor = 1.0
        while cert.verdict is Verdict.REFUTED and factor > 0.05:  # to the edge of certification
            _check_counterexample(cert)
            factor *= SHRINK
            cert = certify(_shrunk(scenario, factor), method="interval")
        if cert.verdict is not Verdict.CERTIFIED:
            continue
        certified += 1
        scenario = cert.scenario
        assert cert.margin < 0.0
        faces = {f.name: f for f in cert.faces}
        for model in face_models(scenario.law.kind, scenario.include_collision):
            values = _hdot(model, scenario, _dense_points(np.array(model.bounds(scenario)), rng))
            values = values[np.isfinite(values)]
            face = faces[model.name]
            long_faces += face.boxes > SECOND_ORDER_AFTER
            assert values.size and face.margin < 0.0
            top = float(np.max(values))
            assert top <= face.margin + _slack(top), (scenario.to_dict(), model.name)
    assert long_faces >= 3, "the second-order form must have joined on some faces"


def test_enclosures_contain_dense_hdot_around_the_argmax_of_random_scenarios() -> None:
    rng = np.random.default_rng(13)
    second_order = arb_checked = scenarios = 0
    while scenarios < ENCLOSED:
        scenario = _random_scenario(rng)
        if scenario is None:
            continue
        scenarios += 1
        leader, vector = scenario.leader, scenario_vector(scenario)
        gains = (scenario.gains.k1, scenario.gains.k2, leader.u_LM, leader.w_LM)
        for model in face_models(scenario.law.kind, scenario.include_collision):
            bounds = np.array(model.bounds(scenario))
            d, extent = bounds.shape[0], bounds[:, 1] - bounds[:, 0]
            probe = bounds[:, 0] + rng.uniform(size=(2000, d)) * extent
            probed = _hdot(model, scenario, probe)
            centre = probe[int(np.argmax(np.where(np.isfinite(probed), probed, -np.inf)))]
            width = extent * rng.choice(FRACTIONS, size=(BOXES, d))
            lo = np.clip(centre - rng.uniform(size=(BOXES, d)) * width, bounds[:, 0], None)
            lo = np.minimum(lo, bounds[:, 1] - width)
            # half of the boxes anywhere on the face (where the margin may be convex)
            lo[BOXES // 2 :] = bounds[:, 0] + rng.uniform(size=(BOXES // 2, d)) * (
                extent - width[BOXES // 2 :]
            )
            hi = lo + width
            programs = me.model_programs(model, leader.forward_only)
            with np.errstate(all="ignore"):
                enclosure, _ = me.enclose_float(programs, lo, hi, vector, gains)  # stacked
                # batches of at most SCALAR_ROWS boxes take the one-box path
                rows = [slice(k, k + SCALAR_ROWS) for k in range(0, BOXES, SCALAR_ROWS)]
                small = [me.enclose_float(programs, lo[r], hi[r], vector, gains)[0] for r in rows]
                small_lo = np.concatenate([np.broadcast_to(e.lo, (e.lo.size,)) for e in small])
                small_hi = np.concatenate([np.broadcast_to(e.hi, (e.hi.size,)) for e in small])
                valid = me._enclose_stacked(
                    programs,
                    lo,
                    hi,
                    0.5 * (lo + hi),
                    [me.point(v) for v in vector],
                    [me.point(g) for g in gains],
                )[6]
            second_order += int(np.sum(np.broadcast_to(valid, (BOXES,))))
            u = rng.uniform(size=(BOXES, SAMPLES, d))
            u[:, : 2**d] = [[(c >> j) & 1 for j in range(d)] for c in range(2**d)]
            values = _hdot(model, scenario, lo[:, None, :] + u * (hi - lo)[:, None, :])
            for i in range(BOXES):
                box = values[i][np.isfinite(values[i])]
                if not box.size:
                    continue
                top, bottom = float(box.max()), float(box.min())
                for upper, lower in (
                    (enclosure.hi[i], enclosure.lo[i]),
                    (small_hi[i], small_lo[i]),
                ):
                    assert top <= upper + _slack(top), (model.name, lo[i], hi[i])
                    assert bottom >= lower - _slack(bottom), (model.name, lo[i], hi[i])
                if i % 4:
                    continue
                arb_box, _ = me.enclose_arb(programs, lo[i].tolist(), hi[i].tolist(), vector, gains)
                arb_checked += 1
                assert not top > float(arb_box.hi.upper()) + _slack(top), (model.name, lo[i])
                assert not bottom < float(arb_box.lo.lower()) - _slack(bottom), (model.name, lo[i])
    assert second_order > 0 and arb_checked > 0
