"""The interval backend on python-flint arb balls: guaranteed enclosures, one box at a time.

An :class:`ArbInterval` is a pair (lo, hi) of *exact* arb numbers (or +-inf). Each
operation evaluates arb balls at exact endpoints and keeps the ball's lower / upper
bound, so rounding is rigorous (arb's error bounds) while the interval stays as tight
as endpoint interval arithmetic (a wide ball would lose the dependency-free hull).
Range reasoning (extrema of sin/cos, poles of tan, the atan2 cut, wrap's jumps) uses
arb's rigorous comparisons: a test that cannot be decided counts as "may happen".

This backend re-proves every box that the float64 search (:mod:`viscert.arithmetic.interval`)
claims, so a certificate never rests on libm's accuracy alone.
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import cache
from typing import TYPE_CHECKING, NamedTuple

from flint import arb, ctx
from viscert.arithmetic.interval import PI_CONSTANT, plain_constant

if TYPE_CHECKING:  # sympy numbers are accepted, but a compiled program holds none
    import sympy as sp

#: Working precision of the re-check [bits]; above float64 so it is never the looser one.
ARB_PRECISION = 64
#: Slack, in periods, of the float pre-test for extrema / poles / jumps (as in
#: viscert.arithmetic.interval); a "no" is trusted only for |endpoints| below
#: :data:`_FLOAT_TEST_LIMIT`.
PERIOD_SLACK = 1e-9
_FLOAT_TEST_LIMIT = 1e6
_INF = arb.pos_inf()
_NEG_INF = arb.neg_inf()
_ZERO, _ONE, _MINUS_ONE = arb(0), arb(1), arb(-1)
with ctx.workprec(128):
    _PI = arb.pi()
_PI_HI = _PI.upper()
_FULL_ANGLE_LO, _FULL_ANGLE_HI = -_PI_HI, _PI_HI


class ArbInterval(NamedTuple):
    """[lo, hi] with exact arb endpoints.

    NaN endpoints are never turned into finite ones: arb's min/max and arithmetic
    propagate NaN and every comparison with NaN is False, which no decision below
    reads as "proved".
    """

    lo: arb
    hi: arb


FULL = ArbInterval(_NEG_INF, _INF)


def arb_point(value: float) -> ArbInterval:
    """The degenerate interval of a float (exact in arb)."""
    v = arb(float(value))
    return ArbInterval(v, v)


def arb_box(lo: float, hi: float) -> ArbInterval:
    return ArbInterval(arb(float(lo)), arb(float(hi)))


def hull(*balls: arb) -> ArbInterval:
    """The tightest ArbInterval containing every ball."""
    lo, hi = balls[0].lower(), balls[0].upper()
    for b in balls[1:]:
        lo, hi = lo.min(b.lower()), hi.max(b.upper())
    return ArbInterval(lo, hi)


def _clip(a: ArbInterval, top: arb) -> ArbInterval:
    """a ∩ [-top, top] for an exact ``top``."""
    lo = a.lo if a.lo > -top else -top
    hi = a.hi if a.hi < top else top
    return ArbInterval(lo, hi)


def _may_contain(a: ArbInterval, offset: float, period: float) -> bool:
    """True unless it is certain that no offset + k period (k integer) lies in a.

    A float test with :data:`PERIOD_SLACK` periods of slack (far above the rounding of
    the conversion and of offset / period for |a| < 1e6); anything else says "may".
    """
    return _may_contain_floats(float(a.lo), float(a.hi), offset, period)


def _may_contain_floats(x: float, y: float, offset: float, period: float) -> bool:
    """:func:`_may_contain` on the floats x = float(a.lo), y = float(a.hi)."""
    if not (abs(x) < _FLOAT_TEST_LIMIT and abs(y) < _FLOAT_TEST_LIMIT):
        return True
    return math.ceil((x - offset) / period - PERIOD_SLACK) <= math.floor(
        (y - offset) / period + PERIOD_SLACK
    )


@cache
def _arb_const(value: int | Fraction | str | sp.Expr) -> ArbInterval:
    """The arb enclosure of a :func:`viscert.arithmetic.interval.plain_constant`."""
    with ctx.workprec(128):
        if isinstance(value, str):
            if value == PI_CONSTANT:
                return hull(arb.pi())
        elif isinstance(value, int | Fraction) and not isinstance(value, bool):
            exact = Fraction(value)
            return hull(arb(exact.numerator) / arb(exact.denominator))
    raise NotImplementedError(f"constant: got {value!r}, expected a rational number or pi")


class ArbIntervals:
    """The :class:`viscert.arithmetic.interval_codegen.IntervalBackend` on exact-endpoint arb
    intervals."""

    @staticmethod
    def const(value: int | Fraction | str | sp.Expr) -> ArbInterval:
        # memoised on the plain form: a sympy Float and a Fraction of equal hash must never
        # meet in one cache (Fraction == Float raises)
        return _arb_const(plain_constant(value))

    @staticmethod
    def add(a: ArbInterval, b: ArbInterval) -> ArbInterval:
        return ArbInterval((a.lo + b.lo).lower(), (a.hi + b.hi).upper())

    @staticmethod
    def neg(a: ArbInterval) -> ArbInterval:
        return ArbInterval(-a.hi, -a.lo)

    @staticmethod
    def mul(a: ArbInterval, b: ArbInterval) -> ArbInterval:
        al, ah, bl, bh = a.lo, a.hi, b.lo, b.hi
        if al is ah and bl is bh:  # two points
            p = al * bl
            return ArbInterval(p.lower(), p.upper())
        if al >= _ZERO:
            if bl >= _ZERO:
                return ArbInterval((al * bl).lower(), (ah * bh).upper())
            if bh <= _ZERO:
                return ArbInterval((ah * bl).lower(), (al * bh).upper())
            if bl < _ZERO and bh > _ZERO:  # b across 0: the corners with a's far end
                return ArbInterval((ah * bl).lower(), (ah * bh).upper())
        elif ah <= _ZERO:
            if bl >= _ZERO:
                return ArbInterval((al * bh).lower(), (ah * bl).upper())
            if bh <= _ZERO:
                return ArbInterval((ah * bh).lower(), (al * bl).upper())
            if bl < _ZERO and bh > _ZERO:
                return ArbInterval((al * bh).lower(), (al * bl).upper())
        elif al < _ZERO and ah > _ZERO:  # a across 0, b of one sign: b's far end
            if bl >= _ZERO:
                return ArbInterval((al * bh).lower(), (ah * bh).upper())
            if bh <= _ZERO:
                return ArbInterval((ah * bl).lower(), (al * bl).upper())
        return hull(al * bl, al * bh, ah * bl, ah * bh)

    @staticmethod
    def recip(a: ArbInterval) -> ArbInterval:
        if a.lo > _ZERO or a.hi < _ZERO:
            return ArbInterval((_ONE / a.hi).lower(), (_ONE / a.lo).upper())
        if a.lo == _ZERO and a.hi > _ZERO:
            return ArbInterval((_ONE / a.hi).lower(), _INF)
        if a.hi == _ZERO and a.lo < _ZERO:
            return ArbInterval(_NEG_INF, (_ONE / a.lo).upper())
        return FULL

    @staticmethod
    def pow_int(a: ArbInterval, n: int) -> ArbInterval:
        if n % 2 == 1:
            return ArbInterval((a.lo**n).lower(), (a.hi**n).upper())
        m = ArbIntervals.abs(a)
        return ArbInterval((m.lo**n).lower(), (m.hi**n).upper())

    @staticmethod
    def sqrt(a: ArbInterval) -> ArbInterval:
        if a.hi < _ZERO:
            return FULL
        lo = a.lo.sqrt().lower() if a.lo > _ZERO else _ZERO
        return ArbInterval(lo if lo > _ZERO else _ZERO, a.hi.sqrt().upper())

    @staticmethod
    def sin(a: ArbInterval) -> ArbInterval:
        return _periodic(a, "sin", math.pi / 2, -math.pi / 2)

    @staticmethod
    def cos(a: ArbInterval) -> ArbInterval:
        return _periodic(a, "cos", 0.0, math.pi)

    @staticmethod
    def tan(a: ArbInterval) -> ArbInterval:
        if not (a.hi - a.lo < _PI) or _may_contain(a, math.pi / 2, math.pi):
            return FULL
        return ArbInterval(a.lo.tan().lower(), a.hi.tan().upper())

    @staticmethod
    def atan2(y: ArbInterval, x: ArbInterval) -> tuple[ArbInterval, bool]:
        """As :meth:`viscert.arithmetic.interval.NumpyIntervals.atan2`, decided exactly on the
        endpoints."""
        cut = x.lo <= _ZERO and y.lo < _ZERO and y.hi >= _ZERO
        origin = x.lo <= _ZERO and x.hi >= _ZERO and y.lo <= _ZERO and y.hi >= _ZERO
        finite = all(v.is_finite() for v in (x.lo, x.hi, y.lo, y.hi))
        if cut or origin or not finite:
            return ArbInterval(_FULL_ANGLE_LO, _FULL_ANGLE_HI), False
        out = hull(*(arb.atan2(yy, xx) for yy in (y.lo, y.hi) for xx in (x.lo, x.hi)))
        return _clip(out, _PI_HI), True

    @staticmethod
    def abs(a: ArbInterval) -> ArbInterval:
        if a.lo >= _ZERO:
            return a
        if a.hi <= _ZERO:
            return ArbInterval(-a.hi, -a.lo)
        return ArbInterval(_ZERO, (-a.lo).max(a.hi))

    @staticmethod
    def sign(a: ArbInterval) -> tuple[ArbInterval, bool]:
        if a.lo > _ZERO:
            return ArbInterval(_ONE, _ONE), True
        if a.hi < _ZERO:
            return ArbInterval(_MINUS_ONE, _MINUS_ONE), True
        lo = _ZERO if a.lo == _ZERO else _MINUS_ONE
        hi = _ZERO if a.hi == _ZERO else _ONE
        return ArbInterval(lo, hi), False

    @staticmethod
    def wrap(a: ArbInterval) -> tuple[ArbInterval, bool]:
        full = ArbInterval(_FULL_ANGLE_LO, _FULL_ANGLE_HI)
        if not (a.lo.is_finite() and a.hi.is_finite()):
            return full, False
        k = round(float((a.lo + a.hi) / 2) / (2 * math.pi))
        shifted = a if k == 0 else ArbIntervals.add(a, ArbIntervals.neg(hull(2 * k * _PI)))
        if shifted.lo > -_PI and shifted.hi <= _PI:
            return shifted, True
        return full, False

    @staticmethod
    def max(a: ArbInterval, b: ArbInterval) -> ArbInterval:
        return ArbInterval(a.lo.max(b.lo), a.hi.max(b.hi))

    @staticmethod
    def min(a: ArbInterval, b: ArbInterval) -> ArbInterval:
        return ArbInterval(a.lo.min(b.lo), a.hi.min(b.hi))


def _periodic(a: ArbInterval, name: str, max_at: float, min_at: float) -> ArbInterval:
    """sin or cos: endpoint values, then 1 / -1 where a maximum / minimum may lie inside."""
    lo, hi = a.lo, a.hi
    if not (lo.is_finite() and hi.is_finite()) or not (hi - lo < 2 * _PI):
        return ArbInterval(_MINUS_ONE, _ONE)
    if lo is hi:
        v = getattr(lo, name)()
        return ArbInterval(v.lower(), v.upper())
    f_lo, f_hi = getattr(lo, name)(), getattr(hi, name)()
    out_lo = f_lo.lower().min(f_hi.lower())  # hull(f_lo, f_hi), written out
    out_hi = f_lo.upper().max(f_hi.upper())
    x, y = float(lo), float(hi)
    two_pi = 2 * math.pi
    new_lo = _MINUS_ONE if _may_contain_floats(x, y, min_at, two_pi) else out_lo.max(_MINUS_ONE)
    new_hi = _ONE if _may_contain_floats(x, y, max_at, two_pi) else out_hi.min(_ONE)
    return ArbInterval(new_lo, new_hi)


def arb_intersect(a: ArbInterval, b: ArbInterval) -> ArbInterval:
    return ArbInterval(a.lo.max(b.lo), a.hi.min(b.hi))


def float_upper(a: arb) -> float:
    """A float >= every point of the ball ``a`` (inf if unbounded)."""
    top = a.upper()
    if not top.is_finite():
        return math.inf
    f = float(top)
    return f if arb(f) >= top else math.nextafter(f, math.inf)


def float_lower(a: arb) -> float:
    """A float <= every point of the ball ``a`` (-inf if unbounded)."""
    return -float_upper(-a)
