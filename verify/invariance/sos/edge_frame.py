"""Polynomial form of hdot on a slanted or distance footprint edge, in the edge's own frame.

A footprint edge whose line misses F (c != 0) and is not at a constant x (issue 14: the
off-centre sector's chords, an edge seen at a grazing angle) is parametrised by the bearing,
rho = c / (n . u(phi)) (:func:`viscert.models.footprint_faces.bearing_parametrised_edge`).
Polynomialised like the paper's front face, but in a frame turned to the edge:

1. The frame. psi = phi - phi_r with (cos phi_r, sin phi_r) = ((1 - q^2), 2 q) / (1 + q^2)
   for a dyadic q ~ tan(phi_mid / 2) (a Pythagorean rotation: exact rationals), phi_mid the
   middle of the edge's bearings. Slots 0, 1 are C = cos psi, S = sin psi, so
   cos phi = c_r C - s_r S and sin phi = s_r C + c_r S exactly, and the set
   {C >= cos_lo, C^2 + S^2 = 1} with cos_lo <= cos psi_max (arb, rounded down; psi_max >=
   the largest |psi| of the edge's ends) contains the edge. The bare bearing is
   phi = phi_r + psi: phi_r goes into the coefficients (arb), psi gets the enclosures of 3.
2. Denominators. Substituting rho = c / (n . u) into the parts of hdot (the polar model's
   :func:`viscert.models.lie.polar_split`, before trigsimp: no multiple angles) leaves
   denominators D^k with D = n . u, linear in (C, S) and of the sign of c on the edge (n . u
   = c / rho). Every part is multiplied by W = (sgn(c) D / N)^m, N >= max sgn(c) D over the
   set (arb, rounded up; sgn(c) D > 0 there is proved too), so 0 < W <= 1 and
   W hdot <= -delta implies hdot <= -delta: the margin is a sound upper bound, as c^m's is.
3. psi. |psi| <= psi_max < pi / 2 on the edge, so psi = asin S. psi S = |S| asin |S| lies in
   [S^2, S^2 + tail S^4] (:func:`viscert.invariance.sos.polynomial.phi_s_enclosure`), used
   for psi S^(2j+1) C^i (the factor S^(2j) C^i >= 0: C > 0 on the edge); and
   |asin S - S| <= ((asin x - x) / x^3) |S|^3 <= odd S^2 with x = sin psi_max >= |S| and
   odd = (asin x - x) / x^2 (rounded up; the ratio is a power series in x^2 with positive
   coefficients, hence increasing), used for psi S^(2j) C^i. The side of each enclosure is
   chosen by the sign of the (state-free) coefficient, as on the front face.
4. Signs are proved constant over the edge with arb balls of phi (the frame's range) and
   theta. One sign that changes along the edge (sgn(r_d - rho) of the law where the edge
   crosses rho = r_d) cuts it into pieces, each with its own frame (:func:`edge_pieces`).

Also framed: an edge at a constant x narrower than the footprint's widest bearing (the
front face's form would prove it on |phi| <= that bearing, far outside the footprint).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from fractions import Fraction
from typing import cast

import sympy as sp
from flint import arb, ctx
from viscert.invariance.sos.polynomial import (
    ARB_BITS,
    PHI_BOUND,
    Bounds,
    FacePolynomials,
    Monomial,
    PartPolynomial,
    Poly,
    _face,
    _sign_value,
    angle_bounds,
    arb_eval,
    fraction_of,
    lower,
    phi_s_enclosure,
    round_down,
    to_arb,
    upper,
)
from viscert.models import symbols as s
from viscert.models.errors import ParameterError
from viscert.models.footprint import Footprint
from viscert.models.visibility import Face

#: The frame's slots: cos psi, sin psi (psi = phi - phi_r), cos theta, sin theta; and psi.
C, S, CT, ST = sp.symbols("c s ct st", real=True)
PSI = sp.Symbol("psi", real=True)
#: The rotation's half-angle tangent q is a multiple of 2**-ROTATION_BITS.
ROTATION_BITS = 12
_GENS = (C, S, CT, ST, PSI)


@dataclass(frozen=True)
class EdgeFrame:
    """The rotation of one edge: exact (cos phi_r, sin phi_r), phi_r itself, and the bounds
    of psi = phi - phi_r on the edge (cos psi >= bounds.cos_lo)."""

    cos_r: Fraction
    sin_r: Fraction
    phi_r: sp.Expr
    bounds: Bounds
    #: |psi - S| <= odd S^2 on the edge (item 3 of the module docstring).
    odd: Fraction
    #: |psi| <= psi_max (rational, rounded up).
    psi_max: Fraction


def edge_frame(face: Face, consts: dict[sp.Symbol, arb], degree: int) -> EdgeFrame:
    """The frame of an edge face whose free coordinates are phi (first) and theta."""
    (var, lo, hi), _ = face.free
    if var != s.phi:
        raise ParameterError("face", face.name, "an edge parametrised by its bearing phi")
    with ctx.workprec(ARB_BITS):
        lo_b, hi_b = arb_eval(lo, consts), arb_eval(hi, consts)
        # In arb, not libm: check-sos must re-derive the same frame on any machine.
        half_tan = ((lo_b + hi_b) / 4).tan().mid()
        q = Fraction(round(fraction_of(half_tan) * 2**ROTATION_BITS), 2**ROTATION_BITS)
        phi_r = cast(sp.Expr, 2 * sp.atan(sp.Rational(q.numerator, q.denominator)))
        r_b = arb_eval(phi_r, consts)
        psi_max = max(upper(abs(lo_b - r_b)), upper(abs(hi_b - r_b)))
        # Past pi / 2, cos psi would not be decreasing in |psi| (nor C > 0 on the edge).
        if not to_arb(psi_max) < arb.pi() / 2:
            raise ParameterError("face", face.name, "an edge seen within 90 deg of its middle")
        bounds = angle_bounds(to_arb(psi_max), degree)
        x = to_arb(bounds.s_max2).sqrt()
        odd = upper((x.asin() - x) / (x * x))
    cos_r = (1 - q * q) / (1 + q * q)
    sin_r = 2 * q / (1 + q * q)
    return EdgeFrame(cos_r, sin_r, phi_r, bounds, odd, psi_max)


def _q(x: Fraction) -> sp.Rational:
    return cast(sp.Rational, sp.Rational(x.numerator, x.denominator))


def _to_frame(expr: sp.Expr, frame: EdgeFrame) -> sp.Expr:
    """cos/sin of phi and theta as the frame's slots, and phi = phi_r + psi."""
    cr, sr = _q(frame.cos_r), _q(frame.sin_r)
    expr = cast(sp.Expr, sp.expand_trig(expr.subs(sp.tan(s.phi), sp.sin(s.phi) / sp.cos(s.phi))))
    expr = expr.subs(
        {
            sp.cos(s.phi): cr * C - sr * S,
            sp.sin(s.phi): sr * C + cr * S,
            sp.cos(s.theta): CT,
            sp.sin(s.theta): ST,
        }
    )
    expr = cast(sp.Expr, expr.subs(s.phi, frame.phi_r + PSI))
    if expr.has(s.phi, s.theta, s.rho):
        raise ParameterError("face", expr, "parts in cos/sin of phi and theta, and phi")
    return expr


def _decide_signs(
    expr: sp.Expr, values: dict[sp.Symbol, arb], forced: dict[sp.Expr, int]
) -> sp.Expr:
    """Every sign(arg) replaced by its value in ``forced`` or by the sign of arg, proved over
    the edge (arb balls of phi and theta: cos and sin of a ball enclose the true values)."""
    for atom in sorted(expr.atoms(sp.sign), key=str):
        value = forced.get(cast(sp.Expr, atom))
        if value is None:
            value = _sign_value(arb_eval(cast(sp.Expr, atom.args[0]), values))
        if value is None:
            raise ParameterError(
                "sign",
                atom,
                "a sign that is constant on the edge (SOS does not split a slanted or distance "
                "edge where the law's sign changes, e.g. at rho = r_d: use --method interval)",
            )
        expr = expr.subs(atom, value)
    return expr


def _split(expr: sp.Expr, line: sp.Expr) -> tuple[sp.Expr, int, sp.Expr]:
    """(numerator, k, kappa) with ``expr`` = numerator / (kappa line^k), kappa a constant
    (else ParameterError: a denominator other than a power of the edge's n . u)."""
    num, den = sp.fraction(sp.together(expr))
    k = sp.Poly(den, C, S).total_degree() if den.has(C, S) else 0
    kappa = sp.cancel(den / line**k)
    if kappa.has(C, S, CT, ST, PSI):
        raise ParameterError("denominator", den, "a power of n . u(phi) (the edge's line)")
    return num, k, kappa


#: A piece of an edge where a sign of the law changes is halved at most this many times; the
#: last undecided pieces (1 / 2**SPLIT_DEPTH of the edge) are proved for both signs.
SPLIT_DEPTH = 6


def _theta_ball() -> arb:
    return arb(0, 1) * arb.pi()


def _ball(lo: Fraction, hi: Fraction) -> arb:
    return to_arb(lo).union(to_arb(hi))


def _sign_pieces(
    atom: sp.Expr, lo: Fraction, hi: Fraction, consts: dict[sp.Symbol, arb]
) -> list[tuple[Fraction, Fraction, int | None]]:
    """[lo, hi] cut into closed pieces on each of which sign(arg) is proved (+-1), merged
    where equal, and the undecided pieces of width (hi - lo) / 2**SPLIT_DEPTH (value None)."""
    out: list[tuple[Fraction, Fraction, int | None]] = []

    def walk(a: Fraction, b: Fraction, depth: int) -> None:
        values = {**consts, s.phi: _ball(a, b), s.theta: _theta_ball()}
        value = _sign_value(arb_eval(cast(sp.Expr, atom.args[0]), values))
        if value == 0:
            value = None  # identically zero over a ball: treat as undecided (both signs)
        if value is not None or depth == SPLIT_DEPTH:
            if out and out[-1][2] == value:  # merged: equal signs, or both undecided
                out[-1] = (out[-1][0], b, value)
            else:
                out.append((a, b, value))
            return
        middle = (a + b) / 2
        walk(a, middle, depth + 1)
        walk(middle, b, depth + 1)

    with ctx.workprec(ARB_BITS):
        walk(lo, hi, 0)
        return _close_roots(atom, out, consts)


def _close_roots(
    atom: sp.Expr,
    pieces: list[tuple[Fraction, Fraction, int | None]],
    consts: dict[sp.Symbol, arb],
) -> list[tuple[Fraction, Fraction, int | None]]:
    """An undecided piece between two decided ones on which arg is proved monotone in phi
    (and free of theta) holds at most one root: left of it the left neighbour's sign, right
    of it the right one's. Each neighbour is extended over it (they overlap there): every
    point is then in a piece with its own sign, and the root (sign 0) is in both, where hdot
    = the mean of the two <= their max (hdot affine in the sign). Other undecided pieces stay
    (proved for both signs)."""
    arg = cast(sp.Expr, atom.args[0])
    slope = sp.diff(arg, s.phi)
    out = list(pieces)
    i = 1
    while i < len(out) - 1:
        (a0, _, left), (a, b, value), (_, b1, right) = out[i - 1], out[i], out[i + 1]
        monotone = not arg.has(s.theta) and (
            _sign_value(arb_eval(slope, {**consts, s.phi: _ball(a, b)})) in (-1, 1)
        )
        if value is None and left is not None and right is not None and monotone:
            out[i - 1 : i + 2] = [(a0, b, left), (a, b1, right)]
        i += 1
    return out


def edge_pieces(
    footprint: Footprint,
    face: Face,
    raw: tuple[sp.Expr, ...],
    consts: dict[sp.Symbol, arb],
    degree: int,
) -> tuple[FacePolynomials, ...]:
    """The polynomial form of hdot on a slanted or distance edge face (module docstring),
    as one piece, or as pieces where a sign of the law changes along the edge.

    ``raw`` are the parts of hdot on it in (phi, theta)
    (:func:`viscert.invariance.sos.faces.symbolic_faces`). The edge's bearings are taken
    as rationals rounded outward (a superset of the edge along its line). A sign whose
    argument is not proved constant there (sgn(r_d - rho) of the law where the edge crosses
    rho = r_d) cuts it (:func:`_sign_pieces`): a piece where the sign is proved +-1 gets that
    value; an undecided piece is proved twice, with +1 and with -1. Sound: hdot is affine in
    the sign's value (checked), so at any point, whatever the sign is there (-1, 0 or 1),
    hdot <= max(hdot(+1), hdot(-1)), and the pieces cover the edge.
    """
    index = int(face.name.removeprefix("edge"))
    (_, lo, hi), _ = face.free
    with ctx.workprec(ARB_BITS):
        lo_q, hi_q = lower(arb_eval(lo, consts)), upper(arb_eval(hi, consts))
        values = {**consts, s.phi: _ball(lo_q, hi_q), s.theta: _theta_ball()}
        atoms = {a for p in raw for a in p.atoms(sp.sign)}
        undecided = sorted(
            (a for a in atoms if _sign_value(arb_eval(cast(sp.Expr, a.args[0]), values)) is None),
            key=str,
        )
    if not undecided:
        return (_piece(footprint, index, face, face.name, (lo_q, hi_q), raw, {}, consts, degree),)
    if len(undecided) > 1:
        raise ParameterError("sign", undecided, "at most one sign changing along the edge")
    atom = cast(sp.Expr, undecided[0])
    dummy = sp.Dummy("sign")
    if any(sp.diff(p.subs(atom, dummy), dummy, 2) != 0 for p in raw):
        raise ParameterError("sign", atom, "a sign that enters hdot affinely")
    out = []
    for k, (a, b, value) in enumerate(_sign_pieces(atom, lo_q, hi_q, consts)):
        for v in (value,) if value is not None else (1, -1):
            name = f"{face.name}[{k}{'+' if v > 0 else '-'}]"
            out.append(_piece(footprint, index, face, name, (a, b), raw, {atom: v}, consts, degree))
    return tuple(out)


def _piece(
    footprint: Footprint,
    index: int,
    edge: Face,
    name: str,
    bearings: tuple[Fraction, Fraction],
    raw: tuple[sp.Expr, ...],
    forced: dict[sp.Expr, int],
    consts: dict[sp.Symbol, arb],
    degree: int,
) -> FacePolynomials:
    """The polynomial form of hdot on the bearings ``bearings`` of edge ``index``."""
    (nx, ny), c = footprint.edges()[index]
    face = Face(
        name,
        edge.constraint,
        edge.h,
        edge.fixed,
        ((s.phi, _q(bearings[0]), _q(bearings[1])), edge.free[1]),
    )
    frame = edge_frame(face, consts, degree)
    with ctx.workprec(ARB_BITS):
        r_b = arb_eval(frame.phi_r, consts)
        phi_ball = r_b + arb(0, 1) * to_arb(frame.psi_max)  # contains the piece's bearings
        values = {**consts, s.phi: phi_ball, s.theta: _theta_ball()}
        decided = [_decide_signs(p, values, forced) for p in raw]
        line = cast(sp.Expr, _to_frame(_q(nx) * sp.cos(s.phi) + _q(ny) * sp.sin(s.phi), frame))
        sign = 1 if c > 0 else -1
        psi_ball = arb(0, 1) * to_arb(frame.psi_max)
        reach = arb_eval(sign * line, {C: psi_ball.cos(), S: psi_ball.sin()})
        if not reach > 0:
            raise ParameterError("face", face.name, "n . u(phi) of the sign of c on the edge")
        scale = upper(reach)
    split = [_split(_to_frame(p, frame), line) for p in decided]
    power = max(k for _, k, _ in split)
    weight = (sign * line / _q(scale)) ** power
    # W part = numerator line^(power - k) (sign / scale)^power / kappa: a polynomial
    # exactly, without a gcd (sympy's cancel is most of the cost otherwise).
    polys = {
        name: _part_polynomial(
            num * line ** (power - k) * (sign / _q(scale)) ** power / kappa, frame, consts
        )
        for name, (num, k, kappa) in zip(("c0", "c1", "c2", "b_u", "b_w"), split, strict=True)
    }
    for name, pp in polys.items():
        top = max((sum(m) for m in pp.upper), default=0)
        if top > degree:
            raise ParameterError(
                "degree", degree, f"at least {top + top % 2} for {face.name} ({name})"
            )
    used = sorted({i for pp in polys.values() for m in pp.upper for i in range(4) if m[i]})
    weight_poly = _exact_poly(cast(sp.Expr, sp.expand(weight)))
    fp = _face(face.name, face.constraint.value, power, polys, used, frame.bounds)
    return dataclasses.replace(
        fp,
        rotation=(frame.cos_r, frame.sin_r),
        weight=weight_poly,
        phi_interval=bearings,
        forced=tuple(forced.items()),
    )


def _exact_poly(expr: sp.Expr) -> Poly:
    """A polynomial with rational coefficients in (C, S) as a Poly dict (slots 0, 1)."""
    out: Poly = {}
    for (a, b), coef in sp.Poly(expr, C, S).terms():
        value = cast(sp.Rational, sp.Rational(coef))  # rational by construction
        out[(a, b, 0, 0)] = Fraction(int(value.p), int(value.q))
    return out


def _part_polynomial(
    expr: sp.Expr, frame: EdgeFrame, consts: dict[sp.Symbol, arb]
) -> PartPolynomial:
    """W part as [lower - error, upper + error], psi replaced by its enclosures (item 3)."""
    try:
        poly = sp.Poly(sp.expand(expr), *_GENS)
    except sp.PolynomialError as err:  # an Abs or another function left in a part
        raise ParameterError("part", expr, "a polynomial after the weight") from err
    even_lo, even_hi = phi_s_enclosure(frame.bounds)  # psi S
    odd_lo: Poly = {(0, 1, 0, 0): Fraction(1), (0, 2, 0, 0): -frame.odd}  # psi
    odd_hi: Poly = {(0, 1, 0, 0): Fraction(1), (0, 2, 0, 0): frame.odd}
    lower_p: Poly = {}
    upper_p: Poly = {}
    error = Fraction(0)

    def add(target: Poly, coef: Fraction, mono: Monomial, times: Poly | None = None) -> None:
        for m, v in (times or {(0, 0, 0, 0): Fraction(1)}).items():
            key = cast(Monomial, tuple(a + b for a, b in zip(mono, m, strict=True)))
            target[key] = target.get(key, Fraction(0)) + coef * v

    with ctx.workprec(ARB_BITS):
        for monom, coef in poly.terms():
            ball = arb_eval(coef, consts)
            q = round_down(fraction_of(ball.mid()))
            err = upper(ball.rad() + abs(to_arb(q) - ball.mid()))
            exps, psi_power = cast(Monomial, tuple(monom[:4])), monom[4]
            if psi_power == 0:
                add(lower_p, q, exps)
                add(upper_p, q, exps)
                error += err
                continue
            if psi_power != 1 or exps[2] or exps[3]:
                raise ParameterError("psi term", coef, "psi only times cos/sin of psi")
            if not (ball > 0 or ball < 0):
                raise ParameterError("psi coefficient", coef, "a coefficient of known sign")
            if exps[1] % 2:  # psi S^(2j+1) C^i = (psi S) S^(2j) C^i, the factor >= 0
                rest = cast(Monomial, (exps[0], exps[1] - 1, 0, 0))
                lo_enc, hi_enc = even_lo, even_hi
            else:  # psi S^(2j) C^i, the factor >= 0
                rest = exps
                lo_enc, hi_enc = odd_lo, odd_hi
            small, big = (lo_enc, hi_enc) if q > 0 else (hi_enc, lo_enc)
            add(lower_p, q, rest, small)
            add(upper_p, q, rest, big)
            error += err * PHI_BOUND  # |psi S^j C^i| <= |psi| < pi / 2 < 2
    return PartPolynomial(lower_p, upper_p, error)
