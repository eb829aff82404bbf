"""Polynomialisation of hdot on each face of dK, generated from
:func:`viscert.models.lie.face_split`.

On a face, hdot = c0 + k1 c1 + k2 c2 + b_u u_L + b_w w_L. Each part becomes a polynomial in
the variables :data:`VARIABLES` = (c, s, ct, st) = (cos phi, sin phi, cos theta, sin theta):

1. ``sign(arg)`` atoms are replaced by the sign of ``arg`` proved on the whole face with arb
   balls (c in [cos_lo, 1], |s| <= s_max, |ct|, |st| <= 1); an undecided sign is an error.
2. Denominators c^m (the only ones the line-of-sight law has; c >= cos_lo > 0 on the face)
   are cleared: every part is multiplied by the same c^m, and c^m hdot <= -delta implies
   hdot <= -delta / c^m <= -delta because 0 < c <= 1.
3. The bare bearing phi appears only as phi * s * c^k (k2's coefficient on the front face) and
   gets the enclosure of :func:`phi_s_enclosure`; the sound side (upper or lower) is chosen by
   the sign of the (state-free) coefficient and of the weight the part is multiplied by.
4. Coefficients (functions of the scenario: L_s cos(alpha), tan(alpha), ...) are evaluated in
   arb from the exact rationals of the scenario floats, rounded to a dyadic rational ``q``
   and the distance to the true value bounded by ``err``; as every variable has |x| <= 1 and
   |phi s c^k| <= pi / 2 < 2 on the face, the part lies within ``sum err * bound`` of the
   rounded polynomial (``PartPolynomial.error``).

Only the line-of-sight law (with feed-forward) is covered: its faces, corners and collision
face all polynomialise this way. The fixed law (atan2 of the dipolar field, rho-dependent
denominators) and the law without feed-forward are *not* covered; :func:`face_polynomials`
raises ParameterError("law", ...) for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import cache
from typing import cast

import sympy as sp
from flint import arb, ctx, fmpq
from viscert.models import symbols as s
from viscert.models.errors import ParameterError
from viscert.models.lie import face_split
from viscert.models.parameters import LawKind, Scenario
from viscert.models.visibility import boundary_faces

Monomial = tuple[int, int, int, int]
Poly = dict[Monomial, Fraction]

C, S, CT, ST = sp.symbols("c s ct st", real=True)
VARIABLES: tuple[sp.Symbol, ...] = (C, S, CT, ST)
PARTS = ("c0", "c1", "c2", "b_u", "b_w")
#: Laws this module polynomialises.
COVERED_LAWS = (LawKind.LOS,)
#: Working precision of the arb evaluation of coefficients [bits].
ARB_BITS = 192
#: Coefficients and bounds are rounded to multiples of 2**-DYADIC_BITS (smaller rationals).
DYADIC_BITS = 64
#: An upper bound of |phi| on every face (|phi| <= alpha < pi / 2).
PHI_BOUND = Fraction(2)


def fraction_of(x: arb) -> Fraction:
    """The exact rational value of an exact arb number (a dyadic)."""
    man, exp = x.mid().man_exp()
    man, exp = int(man), int(exp)
    return Fraction(man * 2**exp) if exp >= 0 else Fraction(man, 2**-exp)


def round_down(x: Fraction, bits: int = DYADIC_BITS) -> Fraction:
    return Fraction(math.floor(x * 2**bits), 2**bits)


def round_up(x: Fraction, bits: int = DYADIC_BITS) -> Fraction:
    return Fraction(math.ceil(x * 2**bits), 2**bits)


def to_arb(q: Fraction) -> arb:
    return arb(fmpq(q.numerator, q.denominator))


def lower(x: arb) -> Fraction:
    """A rational lower bound of the ball ``x``."""
    return round_down(fraction_of(x.lower()))


def upper(x: arb) -> Fraction:
    """A rational upper bound of the ball ``x``."""
    return round_up(fraction_of(x.upper()))


def scenario_rationals(scenario: Scenario) -> dict[sp.Symbol, Fraction]:
    """Every scenario symbol as the exact rational of its float (no rounding at all)."""
    named = scenario.symbol_values()
    return {sym: Fraction(named[str(sym)]) for sym in s.SCENARIO}


def arb_eval(expr: sp.Expr, values: dict[sp.Symbol, arb]) -> arb:
    """A rigorous arb ball of a constant sympy expression (or of one over balls ``values``)."""
    if expr in values:
        return values[cast(sp.Symbol, expr)]
    if expr.is_Integer or expr.is_Rational:
        rational = cast(sp.Rational, expr)
        return arb(fmpq(int(rational.p), int(rational.q)))
    if expr is sp.pi:
        return arb.pi()
    if expr.is_Add:
        total = arb(0)
        for a in expr.args:
            total += arb_eval(cast(sp.Expr, a), values)
        return total
    if expr.is_Mul:
        prod = arb(1)
        for a in expr.args:
            prod *= arb_eval(cast(sp.Expr, a), values)
        return prod
    if expr.is_Pow:
        base, exp = cast(tuple[sp.Expr, sp.Expr], expr.args)
        if exp.is_Integer:
            b = arb_eval(base, values)
            n = int(exp)
            return b**n if n >= 0 else 1 / b ** (-n)
        if exp == sp.Rational(1, 2):
            return arb_eval(base, values).sqrt()
    funcs = {sp.cos: arb.cos, sp.sin: arb.sin, sp.tan: arb.tan}
    if expr.func in funcs:
        return funcs[expr.func](arb_eval(cast(sp.Expr, expr.args[0]), values))
    raise ParameterError(
        "expression", expr, "a constant of +, *, integer powers, pi, cos, sin, tan"
    )


@dataclass(frozen=True)
class Bounds:
    """The rational data of the enclosures: cos(alpha) >= cos_lo, s^2 <= s_max2, and R."""

    cos_lo: Fraction
    s_max2: Fraction
    #: phi s <= s^2 + ... + tail s^(degree): see :func:`phi_s_enclosure`.
    tail: Fraction
    degree: int


def enclosure_bounds(scenario: Scenario, degree: int) -> Bounds:
    """cos_lo <= cos(alpha) (rounded down), s_max2 = 1 - cos_lo^2 >= sin(alpha)^2, and R."""
    with ctx.workprec(ARB_BITS):
        alpha = to_arb(Fraction(scenario.sensor.alpha))
        cos_lo = lower(alpha.cos())
        s_max2 = 1 - cos_lo**2
        x = to_arb(s_max2).sqrt()
        rest = x.asin() - _asin_series(x, degree)
        tail = upper(rest / x ** (degree - 1))
    return Bounds(cos_lo, s_max2, tail, degree)


def _asin_series(x: arb, degree: int) -> arb:
    """x + x^3/6 + 3 x^5/40 + ... up to x^(degree - 3) (the terms phi s keeps exactly)."""
    total, term, n = arb(0), x, 0
    while 2 * n + 1 <= degree - 3:
        total += term * arb(fmpq(math.comb(2 * n, n), 4**n * (2 * n + 1)))
        term *= x * x
        n += 1
    return total


def phi_s_enclosure(bounds: Bounds) -> tuple[Poly, Poly]:
    """(lower, upper) polynomials in s with lower <= phi sin(phi) <= upper on the face.

    Justification: on the face |phi| <= alpha < pi/2, so phi s = |s| asin|s| (an even
    function of s). asin x = sum_n a_n x^(2n+1) with a_n = C(2n, n) / (4^n (2n+1)) > 0, so
    (i) asin x >= x, giving phi s >= s^2; (ii) (asin x - sum_{n<N} a_n x^(2n+1)) / x^(2N+1)
    is a power series with positive coefficients, hence increasing on (0, 1); with
    x^2 <= s_max2 its value is at most ``tail`` (arb, rounded up), giving
    phi s <= sum_{n<N} a_n s^(2n+2) + tail s^(2N+2), 2N + 2 = degree. Checked in tests.
    """
    upper_poly: Poly = {}
    n = 0
    while 2 * n + 2 <= bounds.degree - 2:
        upper_poly[(0, 2 * n + 2, 0, 0)] = Fraction(math.comb(2 * n, n), 4**n * (2 * n + 1))
        n += 1
    upper_poly[(0, bounds.degree, 0, 0)] = bounds.tail
    return {(0, 2, 0, 0): Fraction(1)}, upper_poly


@dataclass(frozen=True)
class PartPolynomial:
    """c^m part in [lower - error, upper + error] on the face (lower == upper if exact)."""

    lower: Poly
    upper: Poly
    error: Fraction


@dataclass(frozen=True)
class FacePolynomials:
    """One face: c^power hdot_part for each part, and the semialgebraic face description."""

    face: str
    constraint: str
    power: int
    parts: dict[str, PartPolynomial]
    #: g_i(x) >= 0 on the face, and e_j(x) = 0 on the face, with a label each.
    inequalities: tuple[tuple[str, Poly], ...]
    equalities: tuple[tuple[str, Poly], ...]
    #: Indices into VARIABLES of the variables the face uses.
    variables: tuple[int, ...]


def _ball_values(bounds: Bounds) -> dict[sp.Symbol, arb]:
    s_max = to_arb(bounds.s_max2).sqrt()
    return {
        C: to_arb(bounds.cos_lo).union(arb(1)),
        S: arb(0, s_max.upper()),
        CT: arb(0, 1),
        ST: arb(0, 1),
        s.phi: arb(0, PHI_BOUND.numerator),
    }


def _to_variables(expr: sp.Expr) -> sp.Expr:
    expr = expr.subs(sp.tan(s.phi), sp.sin(s.phi) / sp.cos(s.phi))
    return expr.subs({sp.cos(s.phi): C, sp.sin(s.phi): S, sp.cos(s.theta): CT, sp.sin(s.theta): ST})


def _decide_signs(
    expr: sp.Expr, consts: dict[sp.Symbol, arb], balls: dict[sp.Symbol, arb]
) -> sp.Expr:
    """Replace every sign(arg) by the sign of arg, proved over the face (arb)."""
    values = {**consts, **balls}
    for atom in sorted(expr.atoms(sp.sign), key=str):
        ball = arb_eval(_to_variables(cast(sp.Expr, atom.args[0])), values)
        if ball == 0:
            value = 0
        elif ball > 0:
            value = 1
        elif ball < 0:
            value = -1
        else:
            raise ParameterError("sign", atom, "a sign that is constant on the face")
        expr = expr.subs(atom, value)
    return expr


def _denominator_power(expr: sp.Expr) -> int:
    _, den = sp.fraction(sp.together(expr))
    poly = sp.Poly(den, *VARIABLES, s.phi, s.rho)
    if len(poly.terms()) != 1 or any(e != 0 for e in poly.monoms()[0][1:]):
        raise ParameterError("denominator", den, "a power of cos(phi)")
    return poly.monoms()[0][0]


def _part_polynomial(
    expr: sp.Expr, power: int, consts: dict[sp.Symbol, arb], bounds: Bounds
) -> PartPolynomial:
    poly = sp.Poly(sp.expand(sp.cancel(expr * C**power)), *VARIABLES, s.phi)
    lo_enc, hi_enc = phi_s_enclosure(bounds)
    lower_p: Poly = {}
    upper_p: Poly = {}
    error = Fraction(0)

    def add(target: Poly, coef: Fraction, mono: Monomial, times: Poly | None = None) -> None:
        for m, v in (times or {(0, 0, 0, 0): Fraction(1)}).items():
            key = tuple(a + b for a, b in zip(mono, m, strict=True))
            target[key] = target.get(key, Fraction(0)) + coef * v  # type: ignore[index]

    with ctx.workprec(ARB_BITS):
        for monom, coef in poly.terms():
            ball = arb_eval(coef, consts)
            q = round_down(fraction_of(ball.mid()))
            err = upper(ball.rad() + abs(to_arb(q) - ball.mid()))
            exps, phi_power = tuple(monom[:4]), monom[4]
            if phi_power == 0:
                add(lower_p, q, exps)  # type: ignore[arg-type]
                add(upper_p, q, exps)  # type: ignore[arg-type]
                error += err
                continue
            # phi * s * c^k only: the coefficient's sign decides which side bounds what.
            if phi_power != 1 or exps[1] != 1 or exps[2] or exps[3]:
                raise ParameterError("phi term", coef, "phi only as phi * sin(phi) * cos(phi)^k")
            if not (ball > 0 or ball < 0):
                raise ParameterError("phi coefficient", coef, "a coefficient of known sign")
            rest = (exps[0], 0, 0, 0)
            small, big = (lo_enc, hi_enc) if q > 0 else (hi_enc, lo_enc)
            add(lower_p, q, rest, small)
            add(upper_p, q, rest, big)
            error += err * PHI_BOUND
    return PartPolynomial(lower_p, upper_p, error)


@cache
def _symbolic_faces(include_collision: bool) -> tuple:
    return tuple((f, face_split(LawKind.LOS, f)) for f in boundary_faces(include_collision))


def face_polynomials(scenario: Scenario, *, degree: int = 4) -> tuple[FacePolynomials, ...]:
    """The polynomial form of hdot on every face of dK for ``scenario`` (LOS law only)."""
    if scenario.law.kind not in COVERED_LAWS:
        raise ParameterError("law", scenario.law.kind.value, "los (the SOS method covers it only)")
    if degree < 4 or degree % 2:
        raise ParameterError("degree", degree, "an even integer >= 4")
    bounds = enclosure_bounds(scenario, degree)
    with ctx.workprec(ARB_BITS):
        consts = {k: to_arb(v) for k, v in scenario_rationals(scenario).items()}
        balls = _ball_values(bounds)
    out = []
    for face, split in _symbolic_faces(scenario.include_collision):
        parts = [_to_variables(_decide_signs(p, consts, balls)) for p in split.parts()]
        if any(p.has(s.rho) for p in parts):
            raise ParameterError("face", face.name, "a face whose parts do not depend on rho")
        power = max(_denominator_power(p) for p in parts)
        polys = {
            n: _part_polynomial(p, power, consts, bounds) for n, p in zip(PARTS, parts, strict=True)
        }
        used = sorted({i for pp in polys.values() for m in pp.upper for i in range(4) if m[i]})
        out.append(_face(face.name, face.constraint.value, power, polys, used, bounds))
    return tuple(out)


def _face(
    name: str,
    constraint: str,
    power: int,
    parts: dict[str, PartPolynomial],
    used: list[int],
    bounds: Bounds,
) -> FacePolynomials:
    ineqs: list[tuple[str, Poly]] = []
    eqs: list[tuple[str, Poly]] = []
    variables: list[int] = []
    if 0 in used or 1 in used:
        variables += [0, 1]
        ineqs.append(("c - cos_lo", {(1, 0, 0, 0): Fraction(1), (0, 0, 0, 0): -bounds.cos_lo}))
        eqs.append(
            (
                "c^2 + s^2 - 1",
                {(2, 0, 0, 0): Fraction(1), (0, 2, 0, 0): Fraction(1), (0, 0, 0, 0): Fraction(-1)},
            )
        )
    if 3 in used:
        variables += [2, 3]
        eqs.append(
            (
                "ct^2 + st^2 - 1",
                {(0, 0, 2, 0): Fraction(1), (0, 0, 0, 2): Fraction(1), (0, 0, 0, 0): Fraction(-1)},
            )
        )
    elif 2 in used:
        variables += [2]
        ineqs.append(("1 - ct^2", {(0, 0, 0, 0): Fraction(1), (0, 0, 2, 0): Fraction(-1)}))
    return FacePolynomials(
        name, constraint, power, parts, tuple(ineqs), tuple(eqs), tuple(variables)
    )


def vertices(scenario: Scenario) -> tuple[tuple[Fraction, Fraction], ...]:
    """The leader-box vertices (u_L, w_L), exact; hdot is affine in them (worst case exact)."""
    u_lo, u_hi = scenario.leader.u_L_interval
    w = Fraction(scenario.leader.w_LM)
    us = sorted({Fraction(u_lo), Fraction(u_hi)})
    ws = sorted({-w, w})
    return tuple((u, v) for u in us for v in ws)
