"""Vectorised interval arithmetic on numpy arrays, with outward rounding.

An :class:`Interval` is a pair (lo, hi) of float64 arrays that encloses a set of reals.
Every operation returns an enclosure of the exact image of its operands: each IEEE
operation (correctly rounded) is followed by one ``np.nextafter`` outwards; library
functions (sin, cos, tan, atan2) are widened by :data:`LIBM_ULPS` ulps and combined with
exact range reasoning (positions of extrema, poles and branch cuts). A NaN endpoint (from
0 * inf, inf - inf, ...) becomes the whole line, so no undefined value ever looks bounded.

:class:`NumpyIntervals` is the backend the interval code generator
(:mod:`viscert.arithmetic.interval_codegen`) runs on; :mod:`viscert.arithmetic.arb` is the same
interface on python-flint arb balls, used to re-prove every box this one proves.
"""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING, ClassVar, NamedTuple, cast

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # sympy numbers are accepted, but a compiled program holds none
    import sympy as sp

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Widening, in ulps of the result, of libm's sin/cos/tan/atan2 (glibc documents <= 1-2).
LIBM_ULPS = 4.0
#: Slack, in periods, when deciding whether an interval may contain an extremum or pole;
#: errs on the side of "contains" (a looser but still sound bound).
PERIOD_SLACK = 1e-9
#: pi rounded down / up: float64 pi lies below the real pi.
PI_LO = float(np.pi)
PI_HI = float(np.nextafter(np.pi, np.inf))
#: The constant pi in a compiled program (which holds no sympy object: its other constants
#: are ints and Fractions, :func:`viscert.arithmetic.interval_codegen.exact_constant`).
PI_CONSTANT = "pi"
INF = float("inf")


class Interval(NamedTuple):
    """The set [lo, hi] elementwise; lo = -inf / hi = +inf for unbounded ends."""

    lo: FloatArray
    hi: FloatArray


def scalar_interval(lo: float, hi: float) -> Interval:
    """The interval [lo, hi] of two scalars (float64 scalars, typed as the arrays they
    broadcast like; the value is unchanged)."""
    return Interval(_scalar(lo), _scalar(hi))


def point(values: FloatArray | float) -> Interval:
    """The degenerate interval [v, v] (exact: v is a float)."""
    v = np.asarray(values, dtype=np.float64)
    return Interval(v, v)


def _sanitise(lo: FloatArray, hi: FloatArray) -> Interval:
    """Replace any interval with a NaN endpoint by the whole line."""
    bad = np.isnan(lo) | np.isnan(hi)
    if np.any(bad):
        lo = np.where(bad, -INF, lo)
        hi = np.where(bad, INF, hi)
    return Interval(lo, hi)


def _outward(lo: FloatArray, hi: FloatArray) -> Interval:
    """One ulp outwards: encloses the exact result of a correctly rounded operation."""
    return _sanitise(np.nextafter(lo, -INF), np.nextafter(hi, INF))


def _widen(lo: FloatArray, hi: FloatArray, ulps: float) -> Interval:
    """``ulps`` ulps outwards (plus one nextafter): for library functions not correctly rounded."""
    with np.errstate(invalid="ignore"):
        lo = np.where(np.isinf(lo), lo, lo - ulps * np.spacing(np.abs(lo)))
        hi = np.where(np.isinf(hi), hi, hi + ulps * np.spacing(np.abs(hi)))
    return _outward(lo, hi)


def _full(shape: tuple[int, ...]) -> Interval:
    return Interval(np.full(shape, -INF), np.full(shape, INF))


def _scalar(value: float) -> FloatArray:
    """``value`` as a float64 scalar, typed as the array it broadcasts like."""
    return cast(FloatArray, np.float64(value))


def _may_contain(lo: FloatArray, hi: FloatArray, offset: float, period: float) -> BoolArray:
    """True where [lo, hi] may contain offset + k period for an integer k (never a false no)."""
    with np.errstate(invalid="ignore"):
        k_lo = np.ceil((lo - offset) / period - PERIOD_SLACK)
        k_hi = np.floor((hi - offset) / period + PERIOD_SLACK)
    return ~(k_lo > k_hi)  # NaN (infinite ends) counts as "may contain"


def plain_constant(value: int | Fraction | str | sp.Expr) -> int | Fraction | str | sp.Expr:
    """A number without sympy: an int (a sympy Integer), a Fraction (the exact value of a
    Rational or Float), :data:`PI_CONSTANT` (pi); a plain one as it is, any other kept (the
    backends refuse it). A compiled program holds its constants in this form, so that it
    unpickles without sympy; each backend gives a number the same enclosure in either form
    (ints are points up to 2**53, every other rational is widened from its nearest float)."""
    if isinstance(value, int | Fraction | str):
        return value
    import sympy as sp

    if value is sp.pi:
        return PI_CONSTANT
    if value.is_Integer:
        return int(value)
    if value.is_Rational or value.is_Float:
        exact = cast(sp.Rational, sp.Rational(value))  # finite: value is Rational or Float
        return Fraction(int(exact.p), int(exact.q))
    return value


def interval_const(value: int | Fraction | str | sp.Expr) -> Interval:
    """An enclosure of a number: a sympy Integer, Rational, Float or pi, or its
    :func:`plain_constant` form; the same enclosure for a number in either form."""
    value = plain_constant(value)
    if isinstance(value, str):
        if value == PI_CONSTANT:
            return Interval(_scalar(PI_LO), _scalar(PI_HI))
    elif isinstance(value, int) and not isinstance(value, bool):
        return point(float(value)) if abs(value) <= 2**53 else _nearest(Fraction(value))
    elif isinstance(value, Fraction):
        return _nearest(value)
    raise NotImplementedError(f"constant: got {value!r}, expected a rational number or pi")


def _nearest(exact: Fraction) -> Interval:
    """The float nearest ``exact`` (correctly rounded), widened outward."""
    nearest = _scalar(float(exact))
    return _outward(nearest, nearest)


class NumpyIntervals:
    """The interval backend on float64 arrays; every method returns a sound enclosure."""

    const: ClassVar[staticmethod[[int | Fraction | str | sp.Expr], Interval]] = staticmethod(
        interval_const
    )

    @staticmethod
    def add(a: Interval, b: Interval) -> Interval:
        with np.errstate(invalid="ignore"):
            return _outward(a.lo + b.lo, a.hi + b.hi)

    @staticmethod
    def neg(a: Interval) -> Interval:
        return Interval(-a.hi, -a.lo)

    @staticmethod
    def mul(a: Interval, b: Interval) -> Interval:
        with np.errstate(invalid="ignore"):
            p = (a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi)
        lo = np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3]))
        hi = np.maximum(np.maximum(p[0], p[1]), np.maximum(p[2], p[3]))
        return _outward(lo, hi)

    @staticmethod
    def recip(a: Interval) -> Interval:
        """1/a; one-sided infinite when a touches 0 at an end, the whole line across 0."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            r_lo, r_hi = 1.0 / a.hi, 1.0 / a.lo
        positive_or_negative = (a.lo > 0.0) | (a.hi < 0.0)
        lo = np.where(positive_or_negative | ((a.lo == 0.0) & (a.hi > 0.0)), r_lo, -INF)
        hi = np.where(positive_or_negative | ((a.hi == 0.0) & (a.lo < 0.0)), r_hi, INF)
        return _outward(lo, hi)

    @staticmethod
    def pow_int(a: Interval, n: int) -> Interval:
        """a**n for an integer n >= 2; tight for even n (the minimum is 0 across 0)."""
        mag_lo = np.where(
            (a.lo <= 0.0) & (a.hi >= 0.0), 0.0, np.minimum(np.abs(a.lo), np.abs(a.hi))
        )
        mag_hi = np.maximum(np.abs(a.lo), np.abs(a.hi))
        if n % 2 == 0:
            return Interval(_pow_abs(mag_lo, n, up=False), _pow_abs(mag_hi, n, up=True))
        lo = np.where(a.lo >= 0.0, _pow_abs(a.lo, n, up=False), -_pow_abs(-a.lo, n, up=True))
        hi = np.where(a.hi >= 0.0, _pow_abs(a.hi, n, up=True), -_pow_abs(-a.hi, n, up=False))
        return _sanitise(lo, hi)

    @staticmethod
    def sqrt(a: Interval) -> Interval:
        """sqrt over the part of a where it is defined (a >= 0); whole line if a < 0."""
        with np.errstate(invalid="ignore"):
            lo = np.nextafter(np.sqrt(np.maximum(a.lo, 0.0)), -INF)
            hi = np.nextafter(np.sqrt(a.hi), INF)
        return _sanitise(np.maximum(lo, 0.0), hi)

    @staticmethod
    def sin(a: Interval) -> Interval:
        return _periodic(a, np.sin, max_at=np.pi / 2, min_at=-np.pi / 2)

    @staticmethod
    def cos(a: Interval) -> Interval:
        return _periodic(a, np.cos, max_at=0.0, min_at=np.pi)

    @staticmethod
    def tan(a: Interval) -> Interval:
        """tan, monotone between poles; the whole line when a may contain a pole."""
        with np.errstate(invalid="ignore"):
            pole = _may_contain(a.lo, a.hi, np.pi / 2, np.pi) | ~(a.hi - a.lo < np.pi)
            out = _widen(np.tan(a.lo), np.tan(a.hi), LIBM_ULPS)
        return Interval(np.where(pole, -INF, out.lo), np.where(pole, INF, out.hi))

    @staticmethod
    def atan2(y: Interval, x: Interval) -> tuple[Interval, BoolArray]:
        """atan2 in (-pi, pi]; [-pi, pi] on boxes meeting the origin or the cut x < 0, y = 0.

        Elsewhere atan2 is continuous on the box and its extremes sit at corners. The second
        value is True where the function is continuous on the box.
        """
        y_lo, y_hi = y.lo + 0.0, y.hi + 0.0  # -0.0 -> +0.0: atan2(-0.0, -1) would be -pi
        corners = [np.arctan2(yy, xx) for yy in (y_lo, y_hi) for xx in (x.lo, x.hi)]
        lo = np.minimum(np.minimum(corners[0], corners[1]), np.minimum(corners[2], corners[3]))
        hi = np.maximum(np.maximum(corners[0], corners[1]), np.maximum(corners[2], corners[3]))
        out = _widen(lo, hi, LIBM_ULPS)
        cut = (x.lo <= 0.0) & (y_lo < 0.0) & (y_hi >= 0.0)
        origin = (x.lo <= 0.0) & (x.hi >= 0.0) & (y_lo <= 0.0) & (y_hi >= 0.0)
        finite = np.isfinite(y_lo) & np.isfinite(y_hi) & np.isfinite(x.lo) & np.isfinite(x.hi)
        bad = cut | origin | ~finite
        lo = np.where(bad, -PI_HI, np.maximum(out.lo, -PI_HI))
        hi = np.where(bad, PI_HI, np.minimum(out.hi, PI_HI))
        return Interval(lo, hi), ~bad

    @staticmethod
    def abs(a: Interval) -> Interval:
        lo = np.where(a.lo >= 0.0, a.lo, np.where(a.hi <= 0.0, -a.hi, 0.0))
        return Interval(lo, np.maximum(np.abs(a.lo), np.abs(a.hi)))

    @staticmethod
    def sign(a: Interval) -> tuple[Interval, BoolArray]:
        """sign; [-1, 1] across 0 (the Filippov set of the switching law). True: no switch."""
        lo = np.where(a.lo > 0.0, 1.0, np.where(a.lo == 0.0, 0.0, -1.0))
        hi = np.where(a.hi < 0.0, -1.0, np.where(a.hi == 0.0, 0.0, 1.0))
        return Interval(lo, hi), (a.lo > 0.0) | (a.hi < 0.0)

    @staticmethod
    def wrap(a: Interval) -> tuple[Interval, BoolArray]:
        """wrap into (-pi, pi]: a shift by 2 pi k inside one branch, else [-pi, pi].

        True where the box stays inside one branch (wrap continuous there).
        """
        with np.errstate(invalid="ignore"):
            k = np.round(0.5 * (a.lo + a.hi) / (2.0 * np.pi))
        k = np.where(np.isfinite(k), k, 0.0)
        two_pi_k = NumpyIntervals.mul(
            point(k), Interval(_scalar(2.0 * PI_LO), _scalar(2.0 * PI_HI))
        )
        shifted = NumpyIntervals.add(a, NumpyIntervals.neg(two_pi_k))
        lo = np.where(k == 0.0, a.lo, shifted.lo)
        hi = np.where(k == 0.0, a.hi, shifted.hi)
        inside = (lo > -PI_LO) & (hi <= PI_LO)
        return (
            Interval(np.where(inside, lo, -PI_HI), np.where(inside, hi, PI_HI)),
            inside,
        )

    @staticmethod
    def max(a: Interval, b: Interval) -> Interval:
        return Interval(np.maximum(a.lo, b.lo), np.maximum(a.hi, b.hi))

    @staticmethod
    def min(a: Interval, b: Interval) -> Interval:
        return Interval(np.minimum(a.lo, b.lo), np.minimum(a.hi, b.hi))


def _pow_abs(x: FloatArray, n: int, *, up: bool) -> FloatArray:
    """x**n for x >= 0, rounded up or down, by repeated multiplication."""
    direction = INF if up else -INF
    out = x
    for _ in range(n - 1):
        with np.errstate(invalid="ignore", over="ignore"):
            out = np.nextafter(out * x, direction)
    return np.maximum(out, 0.0)


def _periodic(a: Interval, fn: np.ufunc, *, max_at: float, min_at: float) -> Interval:
    """sin or cos: endpoint values, then 1 / -1 where a maximum / minimum may lie inside."""
    two_pi = 2.0 * np.pi
    with np.errstate(invalid="ignore"):
        out = _widen(np.minimum(fn(a.lo), fn(a.hi)), np.maximum(fn(a.lo), fn(a.hi)), LIBM_ULPS)
        wide = ~(a.hi - a.lo < two_pi)
    lo = np.where(wide | _may_contain(a.lo, a.hi, min_at, two_pi), -1.0, out.lo)
    hi = np.where(wide | _may_contain(a.lo, a.hi, max_at, two_pi), 1.0, out.hi)
    return Interval(np.clip(lo, -1.0, 1.0), np.clip(hi, -1.0, 1.0))


def intersect(a: Interval, b: Interval) -> Interval:
    """a ∩ b for two enclosures of the same set (never empty when both are sound)."""
    return Interval(np.maximum(a.lo, b.lo), np.minimum(a.hi, b.hi))
