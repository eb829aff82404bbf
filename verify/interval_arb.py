"""The interval backend on python-flint arb balls: guaranteed enclosures, one box at a time.

An :class:`ArbInterval` is a pair (lo, hi) of *exact* arb numbers (or +-inf). Each
operation evaluates arb balls at exact endpoints and keeps the ball's lower / upper
bound, so rounding is rigorous (arb's error bounds) while the interval stays as tight
as endpoint interval arithmetic (a wide ball would lose the dependency-free hull).
Range reasoning (extrema of sin/cos, poles of tan, the atan2 cut, wrap's jumps) uses
arb's rigorous comparisons: a test that cannot be decided counts as "may happen".

This backend re-proves every box that the float64 search (:mod:`verify.interval`)
claims, so a certificate never rests on libm's accuracy alone.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import sympy as sp
from flint import arb

#: Working precision of the re-check [bits]; above float64 so it is never the looser one.
ARB_PRECISION = 64
_INF = arb.pos_inf()
_NEG_INF = arb.neg_inf()


class ArbInterval(NamedTuple):
    """[lo, hi] with exact arb endpoints."""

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
    """The tightest ArbInterval containing every ball; FULL if any is NaN."""
    if any(b.is_nan() for b in balls):
        return FULL
    lo, hi = balls[0].lower(), balls[0].upper()
    for b in balls[1:]:
        lo, hi = lo.min(b.lower()), hi.max(b.upper())
    if lo.is_nan() or hi.is_nan():
        return FULL
    return ArbInterval(lo, hi)


def _clip(a: ArbInterval, bound: arb) -> ArbInterval:
    """a ∩ [-bound, bound] for a ball ``bound`` (its upper end is used)."""
    top = bound.upper()
    lo = a.lo if a.lo > -top else -top
    hi = a.hi if a.hi < top else top
    return ArbInterval(lo, hi)


def _may_contain(a: ArbInterval, offset: arb, period: arb) -> bool:
    """True unless it is certain that no offset + k period (k integer) lies in a."""
    if not (a.lo.is_finite() and a.hi.is_finite()):
        return True
    k = math.floor(float((a.hi - offset) / period))
    for j in (k - 1, k, k + 1):
        c = offset + j * period
        if not (c < a.lo or c > a.hi):
            return True
    return False


class ArbIntervals:
    """The :class:`verify.interval_codegen.IntervalBackend` on exact-endpoint arb intervals."""

    @staticmethod
    def const(value: sp.Expr) -> ArbInterval:
        if value is sp.pi:
            return hull(arb.pi())
        if value.is_Rational or value.is_Float:
            exact = sp.Rational(value)
            return hull(arb(int(exact.p)) / arb(int(exact.q)))
        raise NotImplementedError(f"constant: got {value!r}, expected a rational number or pi")

    @staticmethod
    def add(a: ArbInterval, b: ArbInterval) -> ArbInterval:
        lo, hi = a.lo + b.lo, a.hi + b.hi
        if lo.is_nan() or hi.is_nan():
            return FULL
        return ArbInterval(lo.lower(), hi.upper())

    @staticmethod
    def neg(a: ArbInterval) -> ArbInterval:
        return ArbInterval(-a.hi, -a.lo)

    @staticmethod
    def mul(a: ArbInterval, b: ArbInterval) -> ArbInterval:
        return hull(a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi)

    @staticmethod
    def recip(a: ArbInterval) -> ArbInterval:
        if a.lo > 0 or a.hi < 0:
            return hull(1 / a.lo, 1 / a.hi)
        if a.lo == 0 and a.hi > 0:
            return ArbInterval((1 / a.hi).lower(), _INF)
        if a.hi == 0 and a.lo < 0:
            return ArbInterval(_NEG_INF, (1 / a.lo).upper())
        return FULL

    @staticmethod
    def pow_int(a: ArbInterval, n: int) -> ArbInterval:
        if n % 2 == 1:
            return hull(a.lo**n, a.hi**n)
        m = ArbIntervals.abs(a)
        return hull(m.lo**n, m.hi**n)

    @staticmethod
    def sqrt(a: ArbInterval) -> ArbInterval:
        if a.hi < 0:
            return FULL
        lo = a.lo if a.lo > 0 else arb(0)
        out = hull(lo.sqrt(), a.hi.sqrt())
        return ArbInterval(out.lo if out.lo > 0 else arb(0), out.hi)

    @staticmethod
    def sin(a: ArbInterval) -> ArbInterval:
        return _periodic(a, "sin", arb.pi() / 2, -arb.pi() / 2)

    @staticmethod
    def cos(a: ArbInterval) -> ArbInterval:
        return _periodic(a, "cos", arb(0), arb.pi())

    @staticmethod
    def tan(a: ArbInterval) -> ArbInterval:
        if not (a.hi - a.lo < arb.pi()) or _may_contain(a, arb.pi() / 2, arb.pi()):
            return FULL
        return hull(a.lo.tan(), a.hi.tan())

    @staticmethod
    def atan2(y: ArbInterval, x: ArbInterval) -> tuple[ArbInterval, bool]:
        """As :meth:`verify.interval.NumpyIntervals.atan2`, decided exactly on the endpoints."""
        full = hull(-arb.pi(), arb.pi())
        cut = x.lo <= 0 and y.lo < 0 and y.hi >= 0
        origin = x.lo <= 0 and x.hi >= 0 and y.lo <= 0 and y.hi >= 0
        finite = all(v.is_finite() for v in (x.lo, x.hi, y.lo, y.hi))
        if cut or origin or not finite:
            return full, False
        out = hull(*(arb.atan2(yy, xx) for yy in (y.lo, y.hi) for xx in (x.lo, x.hi)))
        return _clip(out, arb.pi()), True

    @staticmethod
    def abs(a: ArbInterval) -> ArbInterval:
        if a.lo >= 0:
            return a
        if a.hi <= 0:
            return ArbInterval(-a.hi, -a.lo)
        return ArbInterval(arb(0), (-a.lo).max(a.hi))

    @staticmethod
    def sign(a: ArbInterval) -> tuple[ArbInterval, bool]:
        lo = arb(1) if a.lo > 0 else (arb(0) if a.lo == 0 else arb(-1))
        hi = arb(-1) if a.hi < 0 else (arb(0) if a.hi == 0 else arb(1))
        return ArbInterval(lo, hi), bool(a.lo > 0 or a.hi < 0)

    @staticmethod
    def wrap(a: ArbInterval) -> tuple[ArbInterval, bool]:
        pi = arb.pi()
        if not (a.lo.is_finite() and a.hi.is_finite()):
            return hull(-pi, pi), False
        k = round(float((a.lo + a.hi) / 2) / (2 * math.pi))
        shifted = a if k == 0 else ArbIntervals.add(a, ArbIntervals.neg(hull(2 * k * pi)))
        if shifted.lo > -pi and shifted.hi <= pi:
            return shifted, True
        return hull(-pi, pi), False

    @staticmethod
    def max(a: ArbInterval, b: ArbInterval) -> ArbInterval:
        return ArbInterval(a.lo.max(b.lo), a.hi.max(b.hi))

    @staticmethod
    def min(a: ArbInterval, b: ArbInterval) -> ArbInterval:
        return ArbInterval(a.lo.min(b.lo), a.hi.min(b.hi))


def _periodic(a: ArbInterval, name: str, max_at: arb, min_at: arb) -> ArbInterval:
    two_pi = 2 * arb.pi()
    if not (a.lo.is_finite() and a.hi.is_finite()) or not (a.hi - a.lo < two_pi):
        return ArbInterval(arb(-1), arb(1))
    out = hull(getattr(a.lo, name)(), getattr(a.hi, name)())
    lo = arb(-1) if _may_contain(a, min_at, two_pi) else out.lo.max(arb(-1))
    hi = arb(1) if _may_contain(a, max_at, two_pi) else out.hi.min(arb(1))
    return ArbInterval(lo, hi)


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
