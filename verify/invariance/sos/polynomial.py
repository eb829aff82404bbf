"""Polynomialisation of hdot on each face of dK, generated from
:func:`viscert.models.lie.face_split`.

On a face, hdot = c0 + k1 c1 + k2 c2 + b_u u_L + b_w w_L. Each part becomes a polynomial in
four variable slots (x, s, ct, st): ct, st = cos theta, sin theta always; slot 0 is the
face's range-like coordinate and slot 1 its sine. A face of dK has theta and ONE of rho, phi
free (it is two-dimensional), so: on a face where phi varies, (x, s) = (cos phi, sin phi)
(:data:`VARIABLES`); on a face where rho varies (the side faces, phi = +-alpha fixed),
x = t = rho / L_s in [rho_lo / L_s, 1] and slot 1 is unused (:data:`RANGE_VARIABLES`).

1. ``sign(arg)`` atoms are replaced by the sign of ``arg`` proved on the whole face with arb
   balls (c in [cos_lo, 1], |s| <= s_max, |ct|, |st| <= 1, t in its interval). A sign that
   changes on a rho face (the line-of-sight-without-feed-forward law's sgn(r_d - rho) on the
   side faces) splits the face at the root t* of its argument (affine in t) into two closed
   pieces with the sign +-1 on each (:func:`range_pieces`). Sound: off t* one piece has the
   true sign; at t* the law's sgn(0) = 0 and hdot is affine in the sign's value
   (checked), so hdot(t*) = (P+ + P-) / 2 <= max(P+, P-), and both pieces contain t*
   (their ends are rounded outward so that they overlap). Any other undecided sign: error.
2. Denominators c^m (c >= cos_lo > 0) and t^n (t > 0 where rho > 0) are cleared: every part
   is multiplied by the same c^m t^n, and c^m t^n hdot <= -delta implies
   hdot <= -delta / (c^m t^n) <= -delta because 0 < c, t <= 1. (Without the collision face
   the side faces reach t = 0, a point outside the state space: proving the polynomial there
   too only proves more.)
3. The bare bearing phi appears only as phi * s * c^k (k2's coefficient on the front face) and
   gets the enclosure of :func:`phi_s_enclosure`; the sound side (upper or lower) is chosen by
   the sign of the (state-free) coefficient and of the weight the part is multiplied by.
4. Coefficients (functions of the scenario: L_s cos(alpha), tan(alpha), ...) are evaluated in
   arb from the exact rationals of the scenario floats, rounded to a dyadic rational ``q``
   and the distance to the true value bounded by ``err``; as every variable has |x| <= 1 and
   |phi s c^k| <= pi / 2 < 2 on the face, the part lies within ``sum err * bound`` of the
   rounded polynomial (``PartPolynomial.error``).

Covered (:data:`COVERED_LAWS`): the line-of-sight law with feed-forward (``los``) and
without it (``los-measured``, rational in rho on the side faces, whose sgn(r_d - rho) splits
them); every face, corner and the collision face, of the paper's triangle or of a convex
footprint (issue 14: its faces from :mod:`viscert.models.footprint_faces`, bearing edges as
rho faces with t = rho / (far vertex range), edges at a constant x as phi faces in
|phi| <= the widest vertex bearing; slanted and distance edges in their own frame by
:mod:`viscert.invariance.sos.edge_frame`). The fixed law (atan2 of the
dipolar field, rho-dependent denominators that vanish at its field centre) is *not*
covered; :func:`face_polynomials` raises ParameterError("law", ...) for it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import cast

import sympy as sp
from flint import arb, ctx, fmpq
from viscert.invariance.methods import SOS_LAWS
from viscert.invariance.sos.faces import framed_index, symbolic_faces
from viscert.models import symbols as s
from viscert.models.errors import ParameterError
from viscert.models.parameters import LawKind, Scenario
from viscert.models.visibility import Face

Monomial = tuple[int, int, int, int]
Poly = dict[Monomial, Fraction]

C, S, CT, ST = sp.symbols("c s ct st", real=True)
#: t = rho / L_s, slot 0 on the faces where rho varies (phi is fixed there, so c is not).
T = sp.Symbol("t", positive=True)
#: The slots on a face where phi varies, and on one where rho varies (slot 1 unused there).
VARIABLES: tuple[sp.Symbol, ...] = (C, S, CT, ST)
RANGE_VARIABLES: tuple[sp.Symbol, ...] = (T, S, CT, ST)
PARTS = ("c0", "c1", "c2", "b_u", "b_w")
#: Laws this module polynomialises (the registry's list: Sos.applies_to reads the same one).
COVERED_LAWS: tuple[LawKind, ...] = SOS_LAWS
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
        if exp.is_Rational:  # a footprint's constants: cos(atan(y / x)) = x / sqrt(x^2 + y^2)
            b = arb_eval(base, values)
            if not b > 0:
                raise ParameterError("expression", expr, "a rational power of a positive base")
            return b ** arb_eval(exp, values)
    funcs = {sp.cos: arb.cos, sp.sin: arb.sin, sp.tan: arb.tan, sp.atan: arb.atan}
    if expr.func in funcs:
        return funcs[expr.func](arb_eval(cast(sp.Expr, expr.args[0]), values))
    if expr.func is sp.atan2:  # a footprint vertex's bearing
        y, x = (arb_eval(cast(sp.Expr, a), values) for a in expr.args)
        return arb.atan2(y, x)
    raise ParameterError(
        "expression", expr, "a constant of +, *, rational powers, pi, cos, sin, tan, atan"
    )


@dataclass(frozen=True)
class Bounds:
    """The rational data of the enclosures: cos(alpha) >= cos_lo, s^2 <= s_max2, and R."""

    cos_lo: Fraction
    s_max2: Fraction
    #: phi s <= s^2 + ... + tail s^(degree): see :func:`phi_s_enclosure`.
    tail: Fraction
    degree: int


def half_angle(scenario: Scenario) -> arb:
    """An arb ball of the largest |phi| on K: alpha, or a footprint's largest |vertex
    bearing| (a convex polygon with every vertex but F at x > 0 lies within it, < pi / 2)."""
    if scenario.footprint is None:
        return to_arb(Fraction(scenario.sensor.alpha))
    bearings = [abs(arb.atan2(to_arb(y), to_arb(x))) for x, y in scenario.footprint.exact if x or y]
    # The ball with the largest upper end U: every bearing is <= U, and U lies in that ball,
    # so a lower bound of cos over it is <= cos of every bearing.
    return max(bearings, key=lambda b: fraction_of(b.upper()))


def enclosure_bounds(scenario: Scenario, degree: int) -> Bounds:
    """cos_lo <= cos(alpha) (rounded down), s_max2 = 1 - cos_lo^2 >= sin(alpha)^2, and R;
    alpha is :func:`half_angle` (a footprint's widest bearing): every face where phi varies
    lies in |phi| <= alpha, so c >= cos_lo and c^2 + s^2 = 1 describe a superset of it."""
    with ctx.workprec(ARB_BITS):
        return angle_bounds(half_angle(scenario), degree)


def angle_bounds(alpha: arb, degree: int) -> Bounds:
    """The :class:`Bounds` of |angle| <= alpha (an arb ball whose every point is >= the
    largest |angle|, < pi / 2): cos_lo rounded down, s_max2 = 1 - cos_lo^2, and R."""
    with ctx.workprec(ARB_BITS):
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
    """One face (or piece of one): c^power t^range_power hdot_part for each part, and the
    semialgebraic description of the face."""

    face: str
    constraint: str
    power: int
    parts: dict[str, PartPolynomial]
    #: g_i(x) >= 0 on the face, and e_j(x) = 0 on the face, with a label each.
    inequalities: tuple[tuple[str, Poly], ...]
    equalities: tuple[tuple[str, Poly], ...]
    #: Indices of the variable slots the face uses.
    variables: tuple[int, ...]
    #: The power of t = rho / L_s cleared, and the interval of t (None: slot 0 is cos phi).
    range_power: int = 0
    range_interval: tuple[Fraction, Fraction] | None = None
    #: On a footprint's slanted or distance edge (:mod:`viscert.invariance.sos.edge_frame`):
    #: (cos phi_r, sin phi_r) of the edge's frame, slots 0, 1 then being cos and sin of
    #: psi = phi - phi_r; and the weight W (in slots 0, 1) the parts were multiplied by
    #: (0 < W <= 1 on the edge) in place of c^power. None elsewhere.
    rotation: tuple[Fraction, Fraction] | None = None
    weight: Poly | None = None
    #: There too: the (rational) bearings of the piece of the edge, and the signs of the law
    #: fixed on it (a piece where a sign changes is proved for both values, see edge_frame).
    phi_interval: tuple[Fraction, Fraction] | None = None
    forced: tuple[tuple[sp.Expr, int], ...] = ()

    @property
    def symbols(self) -> tuple[sp.Symbol, ...]:
        """What the four slots stand for on this face (c, s: of psi on a turned edge)."""
        return VARIABLES if self.range_interval is None else RANGE_VARIABLES


def _ball_values(
    bounds: Bounds, t_range: tuple[Fraction, Fraction] | None = None
) -> dict[sp.Symbol, arb]:
    s_max = to_arb(bounds.s_max2).sqrt()
    balls = {
        C: to_arb(bounds.cos_lo).union(arb(1)),
        S: arb(0, s_max.upper()),
        CT: arb(0, 1),
        ST: arb(0, 1),
        s.phi: arb(0, PHI_BOUND.numerator),
    }
    if t_range is not None:
        balls[T] = to_arb(t_range[0]).union(to_arb(t_range[1]))
    return balls


def _to_variables(expr: sp.Expr, scale: sp.Expr = s.L_s) -> sp.Expr:
    """cos/sin of phi and theta as slots, and rho = scale t (``scale``: the face's largest
    rho, :func:`range_scale`)."""
    expr = expr.subs(sp.tan(s.phi), sp.sin(s.phi) / sp.cos(s.phi)).subs(s.rho, scale * T)
    # trigsimp merges theta with a constant at a footprint corner of bearing +-45 deg
    # (cos(theta + pi/4)): expanded, such an atom is linear in cos, sin of theta again.
    expr = cast(sp.Expr, expr.replace(_shifted_angle, sp.expand_trig))
    return expr.subs({sp.cos(s.phi): C, sp.sin(s.phi): S, sp.cos(s.theta): CT, sp.sin(s.theta): ST})


def _shifted_angle(e: sp.Basic) -> bool:
    """cos or sin of theta or phi plus something (not of the bare symbol)."""
    if not isinstance(e, sp.cos | sp.sin):
        return False
    arg = e.args[0]
    return arg not in (s.theta, s.phi) and arg.has(s.theta, s.phi)


def _sign_value(ball: arb) -> int | None:
    """The sign of every number in ``ball``, or None if the ball straddles or touches 0."""
    if ball == 0:
        return 0
    if ball > 0:
        return 1
    if ball < 0:
        return -1
    return None


def _decide_signs(
    expr: sp.Expr,
    consts: dict[sp.Symbol, arb],
    balls: dict[sp.Symbol, arb],
    forced: dict[sp.Expr, int] | None = None,
    scale: sp.Expr = s.L_s,
) -> sp.Expr:
    """Replace every sign(arg) by the sign of arg, proved over the face (arb), or by its
    value in ``forced`` (the sign a piece of :func:`range_pieces` gives it)."""
    values = {**consts, **balls}
    forced = forced or {}
    for atom in sorted(expr.atoms(sp.sign), key=str):
        value = forced.get(cast(sp.Expr, atom))
        if value is None:
            arg = _to_variables(cast(sp.Expr, atom.args[0]), scale)
            value = _sign_value(arb_eval(arg, values))
        if value is None:
            raise ParameterError("sign", atom, "a sign that is constant on the face")
        expr = expr.subs(atom, value)
    return expr


@dataclass(frozen=True)
class RangePiece:
    """A closed piece of a rho face: its name, its t interval, the signs fixed on it."""

    name: str
    interval: tuple[Fraction, Fraction]
    forced: dict[sp.Expr, int]


def range_pieces(
    face: Face, parts: tuple[sp.Expr, ...], consts: dict[sp.Symbol, arb], bounds: Bounds
) -> tuple[RangePiece, ...]:
    """The face itself, or its two pieces at the root of the one sign that changes on it.

    Only a face where rho varies (from rho_lo to L_s) can be split: a sign whose argument is
    affine in rho, with root rho*. The pieces [t_lo, t*] and [t*, 1] (t = rho / L_s, ends
    rounded outward so that they overlap, clipped to [t_lo, 1]) carry the sign +-1 of each
    side; see the module docstring for why the root itself is covered.
    """
    rho_bounds = [(lo, hi) for v, lo, hi in face.free if v == s.rho]
    if not rho_bounds:
        return (RangePiece(face.name, (Fraction(0), Fraction(1)), {}),)
    lo_expr, hi_expr = rho_bounds[0]
    scale = range_scale(face)
    with ctx.workprec(ARB_BITS):
        t_lo = max(Fraction(0), lower(arb_eval(lo_expr / hi_expr, consts)))
        whole = (t_lo, Fraction(1))
        values = {**consts, **_ball_values(bounds, whole)}
        atoms = {a for p in parts for a in p.atoms(sp.sign)}
        undecided = sorted(
            (
                a
                for a in atoms
                if _sign_value(arb_eval(_to_variables(cast(sp.Expr, a.args[0]), scale), values))
                is None
            ),
            key=str,
        )
        if not undecided:
            return (RangePiece(face.name, whole, {}),)
        if len(undecided) > 1:
            raise ParameterError("sign", undecided, "at most one sign changing on the face")
        atom = cast(sp.Expr, undecided[0])
        arg = sp.expand(cast(sp.Expr, atom.args[0]))
        slope, offset = sp.diff(arg, s.rho), arg.subs(s.rho, 0)
        state = {s.rho, s.phi, s.theta}
        if sp.expand(arg - slope * s.rho - offset) != 0 or (slope + offset).free_symbols & state:
            raise ParameterError("sign", atom, "a sign whose argument is affine in rho")
        sig = sp.Dummy("sign")
        if any(sp.diff(p.subs(atom, sig), sig, 2) != 0 for p in parts):
            raise ParameterError("sign", atom, "a sign that enters hdot affinely")
        slope_sign = _sign_value(arb_eval(slope, consts))
        if slope_sign is None or slope_sign == 0:
            raise ParameterError("sign", atom, "a sign whose argument has a slope of known sign")
        root_expr = -offset / slope
        root = arb_eval(root_expr / scale, consts)
        below = -slope_sign
        # Clipped to the face: a root at (or, within arb's radius, beyond) an end of the range
        # leaves one piece a single point or the whole face, which the covering still needs.
        split_hi = min(max(upper(root), t_lo), Fraction(1))
        split_lo = min(max(lower(root), t_lo), Fraction(1))
    return (
        RangePiece(f"{face.name}[rho<={root_expr}]", (t_lo, split_hi), {atom: below}),
        RangePiece(f"{face.name}[rho>={root_expr}]", (split_lo, Fraction(1)), {atom: -below}),
    )


def range_scale(face: Face) -> sp.Expr:
    """The largest rho of a face where rho varies (L_s on the paper's side faces, the far
    vertex's range on a footprint's bearing edge): t = rho / scale lies in [t_lo, 1], so
    clearing t^n keeps |weight| <= 1 (L_s elsewhere: rho is fixed there, t unused)."""
    for v, _, hi in face.free:
        if v == s.rho:
            return hi
    return s.L_s


def _denominator_powers(expr: sp.Expr) -> tuple[int, int]:
    """(m, n) with the denominator of ``expr`` a constant times c^m t^n."""
    _, den = sp.fraction(sp.together(expr))
    poly = sp.Poly(den, C, T, S, CT, ST, s.phi, s.rho)
    if len(poly.terms()) != 1 or any(e != 0 for e in poly.monoms()[0][2:]):
        raise ParameterError("denominator", den, "a power of cos(phi) or of rho")
    return poly.monoms()[0][0], poly.monoms()[0][1]


def _part_polynomial(
    expr: sp.Expr,
    power: int,
    consts: dict[sp.Symbol, arb],
    bounds: Bounds,
    range_power: int = 0,
) -> PartPolynomial:
    x0 = T if expr.has(T) or range_power else C
    weight = C**power * T**range_power
    poly = sp.Poly(sp.expand(sp.cancel(expr * weight)), x0, S, CT, ST, s.phi)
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


def face_polynomials(scenario: Scenario, *, degree: int = 4) -> tuple[FacePolynomials, ...]:
    """The polynomial form of hdot on every face (or piece of a face) of dK for ``scenario``
    (laws of :data:`COVERED_LAWS`)."""
    if scenario.law.kind not in COVERED_LAWS:
        covered = ", ".join(k.value for k in COVERED_LAWS)
        raise ParameterError("law", scenario.law.kind.value, f"{covered} (the SOS method covers)")
    if degree < 4 or degree % 2:
        raise ParameterError("degree", degree, "an even integer >= 4")
    bounds = enclosure_bounds(scenario, degree)
    with ctx.workprec(ARB_BITS):
        consts = {k: to_arb(v) for k, v in scenario_rationals(scenario).items()}
    out = []
    for face, symbolic in symbolic_faces(scenario):
        if scenario.footprint and framed_index(scenario.footprint, face.name) is not None:
            from viscert.invariance.sos.edge_frame import edge_pieces

            out.extend(edge_pieces(scenario.footprint, face, symbolic, consts, degree))
            continue
        ranged = any(v == s.rho for v, _, _ in face.free)
        scale = range_scale(face)
        for piece in range_pieces(face, symbolic, consts, bounds):
            t_range = piece.interval if ranged else None
            with ctx.workprec(ARB_BITS):
                balls = _ball_values(bounds, t_range)
                parts = [
                    _to_variables(_decide_signs(p, consts, balls, piece.forced, scale), scale)
                    for p in symbolic
                ]
            if any(p.has(s.rho) or (ranged and p.has(C, S)) for p in parts):
                raise ParameterError("face", face.name, "parts in (cos phi, sin phi) or in rho")
            powers = [_denominator_powers(p) for p in parts]
            power, range_power = max(m for m, _ in powers), max(n for _, n in powers)
            polys = {
                n: _part_polynomial(p, power, consts, bounds, range_power)
                for n, p in zip(PARTS, parts, strict=True)
            }
            used = sorted({i for pp in polys.values() for m in pp.upper for i in range(4) if m[i]})
            out.append(
                _face(
                    piece.name,
                    face.constraint.value,
                    power,
                    polys,
                    used,
                    bounds,
                    t_range,
                    range_power,
                )
            )
    return tuple(out)


def _face(
    name: str,
    constraint: str,
    power: int,
    parts: dict[str, PartPolynomial],
    used: list[int],
    bounds: Bounds,
    t_range: tuple[Fraction, Fraction] | None = None,
    range_power: int = 0,
) -> FacePolynomials:
    ineqs: list[tuple[str, Poly]] = []
    eqs: list[tuple[str, Poly]] = []
    variables: list[int] = []
    if t_range is not None:
        if 0 in used:
            t_lo, t_hi = t_range
            variables += [0]
            # One quadratic, not two linear constraints: the degree-2 multiplier of
            # (t - t_lo)(t_hi - t) cancels the t^degree term that sigma_0's Gram floor puts
            # in (a linear g's multiplier cannot reach that degree).
            ineqs.append(
                (
                    "(t - t_lo)(t_hi - t)",
                    {
                        (2, 0, 0, 0): Fraction(-1),
                        (1, 0, 0, 0): t_lo + t_hi,
                        (0, 0, 0, 0): -t_lo * t_hi,
                    },
                )
            )
    elif 0 in used or 1 in used:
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
        name,
        constraint,
        power,
        parts,
        tuple(ineqs),
        tuple(eqs),
        tuple(variables),
        range_power,
        t_range,
    )


def vertices(scenario: Scenario) -> tuple[tuple[Fraction, Fraction], ...]:
    """The leader-box vertices (u_L, w_L), exact; hdot is affine in them (worst case exact)."""
    u_lo, u_hi = scenario.leader.u_L_interval
    w = Fraction(scenario.leader.w_LM)
    us = sorted({Fraction(u_lo), Fraction(u_hi)})
    ws = sorted({-w, w})
    return tuple((u, v) for u in us for v in ws)
