"""z3's front-face query: the optional baseline of issue 13 ("8x faster than z3 on the front
face alone"). z3-solver is NOT a dependency of viscert: install it into the benchmark's own
environment (``pip install z3-solver``); without it :func:`available` is False and the
benchmarks print why there is no ratio.

z3 has no sin/cos, so the query is the front face polynomialised exactly as the SOS method does
(:mod:`viscert.invariance.sos.polynomial`: x = cos phi, s = sin phi, cos/sin theta as
variables tied by x^2 + s^2 = 1 etc., denominators cleared, the bearing enclosed, coefficient
rounding errors added): for every leader vertex of the front face, z3's nonlinear real
arithmetic (nlsat) is asked for a point of the face's set {g_i >= 0, e_j = 0} with
T(x; k1, k2) >= 0. "unsat" for every vertex proves max hdot < 0 on the front face (T is a
sound upper polynomial of c^m hdot, c^m > 0), the same claim as the interval certificate's
front face. Only z3's own ``check()`` is timed (building the terms is not).
"""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable
from fractions import Fraction
from typing import Any

from viscert.invariance.sos import sos_conditions
from viscert.invariance.sos.putinar import Condition
from viscert.models.parameters import Scenario

#: The face z3 is asked about.
FACE = "front"


def available() -> bool:
    """True iff z3 can be imported here (it is optional: never a package dependency)."""
    return importlib.util.find_spec("z3") is not None


def _poly(z3: Any, variables: list[Any], p: dict) -> Any:
    terms = []
    for mono, coef in p.items():
        term = z3.RealVal(f"{Fraction(coef).numerator}/{Fraction(coef).denominator}")
        for v, power in zip(variables, mono, strict=True):
            if power:
                term = term * v**power
        terms.append(term)
    return z3.Sum(terms) if terms else z3.RealVal(0)


def _solver(z3: Any, cond: Condition, k1: Fraction, k2: Fraction) -> Any:
    """z3 solver asserting: a point of the face's set where T >= 0."""
    variables = [z3.Real(f"x{i}") for i in range(4)]
    solver = z3.Solver()
    for _, g, _ in cond.multipliers:
        solver.add(_poly(z3, variables, g) >= 0)
    for _, e, _ in cond.equalities:
        solver.add(_poly(z3, variables, e) == 0)
    target = {
        m: cond.base.get(m, 0) + k1 * cond.p1.get(m, 0) + k2 * cond.p2.get(m, 0)
        for m in set(cond.base) | set(cond.p1) | set(cond.p2)
    }
    solver.add(_poly(z3, variables, target) >= 0)
    return solver


def front_face(
    scenario: Scenario, *, degree: int = 4, clock: Callable[[], float] = time.perf_counter
) -> tuple[float, list[str]]:
    """(seconds of z3's checks on ``clock``, their answers) for every front-face vertex
    condition.

    Every answer "unsat" proves the front face; "sat" or "unknown" proves nothing (the
    polynomial is an upper enclosure). The conditions are derived (and cached) first.
    """
    import z3  # pyright: ignore[reportMissingImports]  (optional: the benchmark's own venv)

    k1, k2 = Fraction(scenario.gains.k1), Fraction(scenario.gains.k2)
    conditions = [c for c in sos_conditions(scenario, degree=degree) if c.face == FACE]
    seconds, answers = 0.0, []
    for cond in conditions:
        solver = _solver(z3, cond, k1, k2)
        start = clock()
        answers.append(str(solver.check()))
        seconds += clock() - start
    return seconds, answers
