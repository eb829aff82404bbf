"""What an SOS search may reuse without weakening anything it proves.

1. The polynomial conditions of a scenario (:func:`search_conditions`). Their derivation
   (arb evaluation of the symbolic parts, ~50 ms) depends on the gains only if a part of
   hdot contains k1 or k2 -- and hdot = c0 + k1 c1 + k2 c2 + ... is split so that none
   does. When the symbolic parts of every face are gain-free, the conditions are cached
   per (scenario without its gains, degree): a bisection or a sweep over gains derives them
   once. If a part ever depends on a gain, the full scenario is the key. The checker of
   certificate files (``check-sos``) never uses this cache: it re-derives.
2. The exact check of a repeated condition (:func:`round_and_check`). Faces that do not
   see u_L or w_L give the same condition at several leader vertices, and the direct
   back end gives the copies the same solution object. Same polynomials and same
   numbers give the same rational certificate and the same check, so the first copy's
   passed check is reused (under the copy's own labels). A failed check is redone for
   every copy, so each failure keeps its own message.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction
from functools import lru_cache

from viscert.invariance.sos.exact import ExactCertificate, check, round_solution
from viscert.invariance.sos.faces import symbolic_faces
from viscert.invariance.sos.identity import ByObject
from viscert.invariance.sos.polynomial import (
    COVERED_LAWS,
    Poly,
    face_polynomials,
    vertices,
)
from viscert.invariance.sos.putinar import Condition, Solution, condition
from viscert.models import symbols as s
from viscert.models.parameters import Gains, Scenario

#: Scenarios (without gains) whose conditions are kept per process, per degree.
CACHED_SCENARIOS = 64
#: The gains every gain-free cache key carries (any valid pair would do).
KEY_GAINS = Gains(1.0, 1.0)


def fresh_conditions(scenario: Scenario, *, degree: int) -> list[Condition]:
    """Every (face, leader vertex) condition of the scenario, derived now (no cache)."""
    return [
        condition(fp, v, degree)
        for fp in face_polynomials(scenario, degree=degree)
        for v in vertices(scenario)
    ]


def gain_free(scenario: Scenario) -> bool:
    """True iff no symbolic part of hdot on any face of ``scenario`` contains k1 or k2."""
    if scenario.law.kind not in COVERED_LAWS:
        return False  # face_polynomials refuses it anyway; do not derive its parts here
    return not any(part.has(s.k1, s.k2) for _, parts in symbolic_faces(scenario) for part in parts)


def search_conditions(scenario: Scenario, *, degree: int) -> list[Condition]:
    """:func:`fresh_conditions`, cached per scenario without its gains when that is exact.

    The conditions are values: nothing in the package mutates a Condition's polynomials.
    """
    key = dataclasses.replace(scenario, gains=KEY_GAINS) if gain_free(scenario) else scenario
    return list(_cached(key, degree))


@lru_cache(maxsize=CACHED_SCENARIOS)
def _cached(scenario: Scenario, degree: int) -> tuple[Condition, ...]:
    return tuple(fresh_conditions(scenario, degree=degree))


def _items(p: Poly) -> tuple:
    return tuple(sorted((m, v) for m, v in p.items() if v != 0))


def _math_of(cond: Condition) -> tuple:
    """Everything of a condition the exact check reads, except its labels."""
    return (
        cond.variables,
        cond.degree,
        cond.basis,
        tuple((label, _items(g), b) for label, g, b in cond.multipliers),
        tuple((label, _items(e), m) for label, e, m in cond.equalities),
        _items(cond.base),
        _items(cond.p1),
        _items(cond.p2),
    )


#: One tuple object per distinct :func:`_math_of` value: equal maths, one object, so that a
#: key compares them by identity (hashing the Fractions of a whole condition on every lookup
#: is most of the cost of a cheap check). Cleared when full: a miss then, never a false hit.
_CANONICAL: dict[tuple, tuple] = {}


def _canonical_math(cond: Condition) -> tuple:
    math = _math_of(cond)
    if len(_CANONICAL) >= CACHED_SCENARIOS * 64:
        _CANONICAL.clear()
    return _CANONICAL.setdefault(math, math)


#: The canonical :func:`_math_of` of a condition, once per condition object.
_math = ByObject(_canonical_math)


def round_and_check(
    conditions: list[Condition],
    solutions: tuple[Solution, ...],
    deltas: list[Fraction],
    *,
    k1: Fraction,
    k2: Fraction,
) -> tuple[tuple[ExactCertificate, ...], tuple[tuple[bool, str], ...]]:
    """Round every solution (with its margin ``deltas[i]``) and check it exactly; a passed
    check of a copy (same polynomials, same solution object, same delta) is reused."""
    # Keyed by the ids of the solution and of the canonical math tuple; each entry holds both
    # objects, so neither id can be reused while it lives (the solutions tuple holds the rest).
    passed: dict[tuple, tuple[ExactCertificate, tuple[bool, str], tuple]] = {}
    certs: list[ExactCertificate] = []
    checks: list[tuple[bool, str]] = []
    for cond, sol, delta in zip(conditions, solutions, deltas, strict=True):
        math = _math(cond)
        key = (id(sol), delta, id(math))
        if key in passed:
            cert, outcome, _ = passed[key]
            certs.append(cert.relabelled(cond))
            checks.append(outcome)
            continue
        cert = round_solution(cond, sol, k1=k1, k2=k2, delta=delta)
        outcome = check(cert)
        if outcome[0]:
            passed[key] = (cert, outcome, math)
        certs.append(cert)
        checks.append(outcome)
    return tuple(certs), tuple(checks)
