"""Conditions that are copies of one another, exactly or up to the sign of some variables.

Faces that do not see u_L or w_L repeat one condition at several leader vertices, and the
formation's mirror symmetry (y -> -y, beta -> -beta, w_L -> -w_L) maps a condition at
(u, w) to one at (u, -w), or one corner to the other, with sin(phi) -> -sin(phi) (and
sin(theta) -> -sin(theta)). If every polynomial of condition B is that of A with x_v -> -x_v
for v in F, then B(x) = A(F x), and a certificate of A maps to one of B:
sigma(F x) = m(F x)^T Q m(F x) = m(x)^T (D Q D) m(x) with D = diag((-1)^(sum_{v in F} m_v)),
lambda_i -> (-1)^(...) lambda_i likewise. The SDP solves A only; B gets the mapped numerical
solution and, like every condition, its own rounding and exact check: a wrong match could
only fail that check, never pass it.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
from numpy.typing import NDArray
from viscert.invariance.sos.polynomial import Monomial, Poly
from viscert.invariance.sos.putinar import Condition, Solution

#: Indices of the variables whose sign is flipped (empty: an exact copy).
Flip = tuple[int, ...]


def _sign(m: Monomial, flip: Flip) -> int:
    return -1 if sum(m[v] for v in flip) % 2 else 1


def _items(p: Poly, flip: Flip = ()) -> tuple:
    return tuple(sorted((m, v * _sign(m, flip)) for m, v in p.items() if v != 0))


def key(cond: Condition, flip: Flip = ()) -> tuple:
    """Everything of the condition the SDP and the check read (not its labels), with the
    variables in ``flip`` negated."""
    return (
        cond.variables,
        cond.degree,
        cond.basis,
        tuple((b, _items(g, flip)) for _, g, b in cond.multipliers),
        tuple((m, _items(e, flip)) for _, e, m in cond.equalities),
        _items(cond.base, flip),
        _items(cond.p1, flip),
        _items(cond.p2, flip),
    )


#: Answers of :func:`distinct` kept at most.
MAX_DISTINCT = 256

#: :func:`distinct`'s answers, by the ids of the conditions (kept with them, so the ids stay
#: valid): a bisection or sweep over gains asks for the same cached conditions again.
_DISTINCT: dict[tuple[int, ...], tuple[tuple[Condition, ...], list[Condition], list]] = {}


def distinct(conditions: list[Condition]) -> tuple[list[Condition], list[tuple[int, Flip]]]:
    """The conditions to solve, and for every condition (its distinct one, the flip to it)."""
    ids = tuple(map(id, conditions))
    hit = _DISTINCT.get(ids)
    if hit is not None and all(a is b for a, b in zip(hit[0], conditions, strict=True)):
        return list(hit[1]), list(hit[2])
    unique, copies = _distinct(conditions)
    if len(_DISTINCT) >= MAX_DISTINCT:
        _DISTINCT.clear()
    _DISTINCT[ids] = (tuple(conditions), unique, copies)
    return list(unique), list(copies)


def _distinct(conditions: list[Condition]) -> tuple[list[Condition], list[tuple[int, Flip]]]:
    # Indexed first by (variables, T's constant part): most flips already fail there.
    first: dict[tuple, list[tuple[tuple, int]]] = {}
    unique: list[Condition] = []
    copies: list[tuple[int, Flip]] = []
    for cond in conditions:
        found = _match(cond, first)
        if found is None:
            first.setdefault(_short(cond), []).append((key(cond), len(unique)))
            found = (len(unique), ())
            unique.append(cond)
        copies.append(found)
    return unique, copies


def _short(cond: Condition, flip: Flip = ()) -> tuple:
    return cond.variables, cond.degree, _items(cond.base, flip)


def _match(cond: Condition, first: dict[tuple, list[tuple[tuple, int]]]) -> tuple[int, Flip] | None:
    flips = (
        flip
        for size in range(len(cond.variables) + 1)
        for flip in itertools.combinations(cond.variables, size)
    )
    for flip in flips:
        candidates = first.get(_short(cond, flip))
        if not candidates:
            continue
        full = key(cond, flip)
        for other, index in candidates:
            if other == full:
                return index, flip
    return None


@functools.lru_cache(maxsize=1024)
def _signs(monomials: tuple[Monomial, ...], flip: Flip) -> NDArray[np.float64]:
    """(-1)^(sum_{v in flip} m_v) per monomial (cached: read only, never written)."""
    signs = np.array([_sign(m, flip) for m in monomials], dtype=np.float64)
    signs.flags.writeable = False
    return signs


def mapped(solution: Solution, cond: Condition, flip: Flip) -> Solution:
    """The solution of A moved to its copy ``cond`` = A with the variables ``flip`` negated."""
    if not flip:
        return solution
    d0 = _signs(cond.basis, flip)
    grams = tuple(
        q * np.outer(d, d)
        for q, d in zip(
            solution.multiplier_grams,
            (_signs(b, flip) for _, _, b in cond.multipliers),
            strict=True,
        )
    )
    lambdas = tuple(
        lam * _signs(m, flip)
        for lam, (_, _, m) in zip(solution.lambdas, cond.equalities, strict=True)
    )
    return Solution(
        gram=solution.gram * np.outer(d0, d0),
        multiplier_grams=grams,
        lambdas=lambdas,
        delta=solution.delta,
    )
