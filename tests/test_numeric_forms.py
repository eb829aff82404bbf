"""The sympy-free face models and programs (issue 13) are the symbolic path's, value for value.

:func:`viscert.models.numeric_forms.face_models` rebuilds each face from cached source text
and plain values; :func:`viscert.invariance.margin_enclosure.model_programs` looks programs up
by law and face name. Both are checked here against what the sympy path builds directly,
and the sympy-free constants of a program against the sympy numbers they stand for.
"""

from __future__ import annotations

import dataclasses
import pickle
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from viscert.arithmetic.arb import ArbIntervals
from viscert.arithmetic.interval import PI_CONSTANT, interval_const
from viscert.arithmetic.interval_codegen import compile_program, exact_constant
from viscert.invariance.margin_enclosure import face_programs, model_programs
from viscert.models import symbols as s
from viscert.models.numeric import face_model
from viscert.models.numeric_forms import SCENARIO_NAMES, face_models
from viscert.models.parameters import Gains, LawKind, Sensor, default_scenario

SCENARIOS = [
    default_scenario(),
    dataclasses.replace(default_scenario(), gains=Gains(0.7, 5.0)),
    dataclasses.replace(
        default_scenario(),
        formation=dataclasses.replace(
            default_scenario().formation, sensor=Sensor(alpha=1.2, L_s=9.0)
        ),
    ),
]


def test_the_scenario_names_are_the_symbols_order() -> None:
    assert tuple(v.name for v in s.SCENARIO) == SCENARIO_NAMES


@pytest.mark.parametrize("kind", list(LawKind))
@pytest.mark.parametrize("collision", [True, False])
def test_cached_face_models_equal_the_symbolic_ones(kind: LawKind, collision: bool) -> None:
    rng = np.random.default_rng(13)
    models = face_models(kind, collision)
    assert face_models(kind, collision) is models  # one set of objects, however called
    for model in models:
        direct = face_model(kind, model.face)
        assert (model.name, model.constraint) == (direct.face.name, direct.face.constraint.value)
        assert model.free_names == tuple(str(v) for v in direct.free)
        for scenario in SCENARIOS:
            bounds = model.bounds(scenario)
            assert bounds == direct.bounds(scenario)
            lo, hi = np.array(bounds).T
            points = rng.uniform(lo, hi, size=(64, lo.size)).T
            constants = [scenario.symbol_values()[n] for n in SCENARIO_NAMES]
            for a, b in zip(
                model.parts(*points, *constants), direct.parts(*points, *constants), strict=True
            ):
                np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("forward_only", [False, True])
def test_programs_by_name_equal_the_generated_ones(forward_only: bool) -> None:
    for model in face_models(LawKind.LOS_MEASURED, True):
        named = model_programs(model, forward_only)
        assert named is model_programs(model, forward_only)
        assert named == face_programs(model.split, model.free, forward_only)
        assert "sympy" not in pickle.dumps(named).decode("latin-1")


NUMBERS = [
    sp.Integer(0),
    sp.Integer(-3),
    sp.Integer(2**60 + 1),
    sp.Rational(1, 3),
    sp.Rational(-7, 2),
    sp.Float(0.1),
    sp.Float(2.0),
    sp.pi,
]


@pytest.mark.parametrize("number", NUMBERS, ids=str)
def test_a_programs_constant_has_the_enclosure_of_its_sympy_number(number: sp.Expr) -> None:
    exact = exact_constant(number)
    assert isinstance(exact, int | Fraction) or exact == PI_CONSTANT
    a, b = interval_const(exact), interval_const(number)
    assert (float(a.lo), float(a.hi)) == (float(b.lo), float(b.hi))
    assert float(a.lo) <= float(a.hi)
    arb_a, arb_b = ArbIntervals.const(exact), ArbIntervals.const(number)
    assert (str(arb_a.lo), str(arb_a.hi)) == (str(arb_b.lo), str(arb_b.hi))


def test_a_compiled_program_holds_no_sympy_object() -> None:
    x = sp.Symbol("x", real=True)
    program = compile_program([sp.Rational(1, 3) * x + sp.pi + sp.Float(0.25) * x**2], [x])
    assert program.args == ("x",)
    assert "sympy" not in pickle.dumps(program).decode("latin-1")
