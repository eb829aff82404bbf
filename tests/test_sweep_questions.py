"""The questions of a sweep, in process: the envelope's bisection against the line-of-sight
closed form (the side faces need k2 > w_LM / alpha, so w_LM* = k2 alpha), the monotonicity
that makes its w_LM answer cover [0, w_lm_max], and certify rows against ``certify``."""

from __future__ import annotations

import math
import tomllib
from typing import Any

import numpy as np
from viscert.invariance.certificate import Verdict
from viscert.invariance.certify import certify
from viscert.sweep.runner import answer_point
from viscert.sweep.spec import parse_spec

#: The search interval of w_LM [rad/s] and the bisection steps of the envelope tests.
W_RANGE = (0.0, 2.0)
STEPS = 8


def spec_of(text: str) -> Any:
    return parse_spec(tomllib.loads(text))


def test_the_w_lm_envelope_brackets_the_closed_form_k2_alpha() -> None:
    spec = spec_of(
        f"""
        question = "envelope"
        [fixed]
        law = "los"
        k1 = 3.0
        [axes]
        k2 = [1.5]
        [envelope]
        of = ["w_lm"]
        w_lm_min = {W_RANGE[0]}
        w_lm_max = {W_RANGE[1]}
        steps = {STEPS}
        method = "interval"
        """
    )
    for point in spec.points():
        cells = answer_point(spec.question, point.values)
        values = dict(point.values)
        closed_form = values["k2"] * math.radians(values["alpha_deg"])
        best, bound = float(cells["w_lm_max"]), float(cells["w_lm_bound"])
        assert cells["verdict"] == "certified"
        assert best <= closed_form <= bound
        assert bound - best <= (W_RANGE[1] - W_RANGE[0]) / 2**STEPS * (1 + 1e-12)
        # the answer covers [0, w_lm_max]: certified at a grid below it, refuted just above
        scenario = point.scenario()
        for w in np.linspace(0.0, best, 3):
            changed = type(scenario).from_dict({**scenario.to_dict(), "w_LM": float(w)})
            assert certify(changed, method="interval").verdict is Verdict.CERTIFIED
        above = type(scenario).from_dict({**scenario.to_dict(), "w_LM": closed_form * 1.01})
        assert certify(above).verdict is Verdict.REFUTED


def test_an_envelope_certified_at_the_top_has_no_bound_and_none_at_the_bottom() -> None:
    top = spec_of(
        'question = "envelope"\n[fixed]\nlaw = "los"\nk2 = 1.0\n'
        '[envelope]\nof = ["w_lm"]\nw_lm_max = 0.2\n'
    )
    point = next(top.points())
    cells = answer_point(top.question, point.values)
    assert (cells["verdict"], cells["w_lm_max"], cells["w_lm_bound"]) == ("certified", "0.2", "")
    # k1 = 1, k2 = 2 is refuted at the front corners whatever w_LM (README): nothing certified
    none = spec_of(
        'question = "envelope"\n[fixed]\nlaw = "los"\nk1 = 1.0\nk2 = 2.0\n'
        '[envelope]\nof = ["w_lm"]\n'
    )
    point = next(none.points())
    cells = answer_point(none.question, point.values)
    assert (cells["verdict"], cells["w_lm_max"], cells["w_lm_bound"]) == ("refuted", "", "0.0")


def test_certify_cells_are_the_certificate_of_certify() -> None:
    spec = spec_of('[fixed]\nlaw = "los"\n[axes]\nk1 = [1.0, 2.0]\n')
    for point in spec.points():
        cells = answer_point(spec.question, point.values)
        cert = certify(point.scenario())
        assert cells == {
            "verdict": cert.verdict.value,
            "margin": repr(cert.margin),
            "method": cert.method,
            "digest": cert.digest(),
        }


def test_region_cells_bracket_the_side_face_closed_form() -> None:
    spec = spec_of('question = "region"\n[fixed]\nlaw = "los"\n[region]\nk2 = 2.0\n')
    point = next(spec.points())
    cells = answer_point(spec.question, point.values)
    values = dict(point.values)
    closed_form = values["w_lm"] / math.radians(values["alpha_deg"])  # k2 > w_LM / alpha
    assert cells["verdict"] == "certified"
    assert float(cells["k2_min_lower"]) <= closed_form < float(cells["k2_min"])
    assert float(cells["k1_min_lower"]) <= float(cells["k1_min"])
    assert int(cells["vertices"]) >= 3 and cells["digest"].startswith("sha256:")


def test_the_u_lm_envelope_reports_a_certified_value_and_an_uncertified_bound() -> None:
    spec = spec_of(
        'question = "envelope"\n[fixed]\nlaw = "los"\nk1 = 1.5\n'
        '[envelope]\nof = ["u_lm"]\nu_lm_min = 0.05\nu_lm_max = 40.0\nsteps = 4\n'
    )
    point = next(spec.points())
    cells = answer_point(spec.question, point.values)
    scenario = point.scenario()
    best, bound = float(cells["u_lm_max"]), float(cells["u_lm_bound"])
    assert 0.05 <= best < bound <= 40.0 and cells["verdict"] == "certified"
    at = {v: type(scenario).from_dict({**scenario.to_dict(), "u_LM": v}) for v in (best, bound)}
    assert certify(at[best]).verdict is Verdict.CERTIFIED
    assert certify(at[bound]).verdict is not Verdict.CERTIFIED
