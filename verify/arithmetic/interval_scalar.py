"""Straight-line interval code on Python floats, one box at a time: the kernel of small batches.

On a batch of a few boxes, a numpy interval operation costs its ~10 numpy calls of ~0.7 us
each whatever the batch size (a multiplication: four products, six minima/maxima, two
nextafter), so a face certified in one or two boxes spends its time in call overhead. The
same operations on Python floats cost ~0.1 us each. :func:`scalar_kernel` translates a program
into one function of the float endpoints of ONE box, each slot two local floats, written to
give exactly what :class:`viscert.arithmetic.interval.NumpyIntervals` gives:

* IEEE +, -, *, / and sqrt are correctly rounded in Python as in numpy, ``math.nextafter`` is
  ``np.nextafter``, and every ``np.minimum(a, b)`` / ``np.maximum(a, b)`` is written
  ``a if a < b else b`` / ``a if a > b else b``, numpy's own rule (b on ties, so the sign of a
  zero is numpy's too);
* NaN endpoints become the whole line right after the operation that makes them, where the
  numpy kernel defers it (see ``PROPAGATING`` there: the same values);
* sin and cos use libm through ``math`` (the values numpy's float64 loops give on this
  platform; tests/test_interval_scalar.py compares them) widened by LIBM_ULPS ulps as numpy's;
* tan, atan2 and wrap (libm functions numpy evaluates with its own SIMD code) call the numpy
  backend's method on one-element arrays: the numpy values exactly.

:func:`viscert.arithmetic.interval_kernel.one_box` builds and keeps these functions; the
branch and bound's float pass (:mod:`viscert.invariance.margin_enclosure`) runs them on
batches of at most :data:`SCALAR_ROWS` finite boxes. tests/test_interval_scalar.py checks
them bit for bit against the interpreter on random programs and hostile boxes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from viscert.arithmetic.interval import (
    INF,
    LIBM_ULPS,
    PERIOD_SLACK,
    Interval,
    NumpyIntervals,
)

if TYPE_CHECKING:
    from viscert.arithmetic.interval_codegen import Program

#: Batches of at most this many boxes run one box at a time on floats (measured: above it
#: the numpy kernel's per-call overhead is shared by enough boxes to win).
SCALAR_ROWS = 8

#: Operations written out on floats; anything else calls the numpy backend on one box.
WRITTEN = frozenset(
    {"const", "add", "neg", "mul", "abs", "max", "min", "sign", "sin", "cos"}
    | {"recip", "pow_int", "sqrt"}
)
#: Operations that return (value, smooth) (as interval_kernel.SWITCHING).
_SWITCHING = frozenset({"sign", "wrap", "atan2"})


def _min(a: str, b: str) -> str:
    return f"({a} if {a} < {b} else {b})"


def _max(a: str, b: str) -> str:
    return f"({a} if {a} > {b} else {b})"


def _whole_if_nan(lo: str, hi: str) -> str:
    return f"if {lo} != {lo} or {hi} != {hi}: {lo} = -_INF; {hi} = _INF"


def _periodic(fn: str, max_at: str, min_at: str, lo: str, hi: str, al: str, ah: str) -> list[str]:
    """``interval_kernel._inline_periodic`` on floats (non-finite ends: [-1, 1], as numpy's)."""

    def contains(offset: str) -> str:
        k_lo = f"_ceil(({al} - {offset}) / _TWO_PI - _SLACK)"
        k_hi = f"_floor(({ah} - {offset}) / _TWO_PI + _SLACK)"
        return f"not ({k_lo} > {k_hi})"

    return [
        f"if -_INF < {al} and {ah} < _INF:",
        f"    _f0 = {fn}({al}); _f1 = {fn}({ah})",
        f"    _wl = {_min('_f0', '_f1')}; _wh = {_max('_f0', '_f1')}",
        "    _wl = _nextafter(_wl - _ULPS * _ulp(abs(_wl)), -_INF)",
        "    _wh = _nextafter(_wh + _ULPS * _ulp(abs(_wh)), _INF)",
        f"    _wide = not ({ah} - {al} < _TWO_PI)",
        f"    {lo} = -1.0 if _wide or {contains(min_at)} else _wl",
        f"    {hi} = 1.0 if _wide or {contains(max_at)} else _wh",
        f"    {lo} = {_max(lo, '-1.0')}; {lo} = {_min(lo, '1.0')}",
        f"    {hi} = {_max(hi, '-1.0')}; {hi} = {_min(hi, '1.0')}",
        "else:",
        f"    {lo} = -1.0; {hi} = 1.0",
    ]


def _pow_abs(x: str, n: int, up: bool, out: str) -> list[str]:
    """``interval._pow_abs`` on floats: n - 1 multiplications, each rounded outward."""
    direction = "_INF" if up else "-_INF"
    lines = [f"{out} = {x}"]
    lines += [f"{out} = _nextafter({out} * {x}, {direction})" for _ in range(n - 1)]
    return [*lines, f"{out} = {_max(out, '0.0')}"]


def _written(op: str, slot: int, args: tuple[int, ...], param: Any) -> list[str]:
    """Lines computing slot ``slot`` (lo, hi and, if switching, its flag) on floats."""
    lo, hi = f"l{slot}", f"h{slot}"
    al, ah = f"l{args[0]}", f"h{args[0]}"
    if op == "neg":
        return [f"{lo} = -{ah}; {hi} = -{al}"]
    if op == "abs":
        return [
            f"{lo} = {al} if {al} >= 0.0 else (-{ah} if {ah} <= 0.0 else 0.0)",
            f"_a = abs({al}); _b = abs({ah}); {hi} = {_max('_a', '_b')}",
        ]
    if op == "sign":
        return [
            f"{lo} = 1.0 if {al} > 0.0 else (0.0 if {al} == 0.0 else -1.0)",
            f"{hi} = -1.0 if {ah} < 0.0 else (0.0 if {ah} == 0.0 else 1.0)",
            f"s{slot} = {al} > 0.0 or {ah} < 0.0",
        ]
    if op == "sin":
        return _periodic("_sin", "_HALF_PI", "-_HALF_PI", lo, hi, al, ah)
    if op == "cos":
        return _periodic("_cos", "0.0", "_PI", lo, hi, al, ah)
    if op == "recip":  # NumpyIntervals.recip
        return [
            f"_pn = {al} > 0.0 or {ah} < 0.0",
            f"{lo} = _inv({ah}) if _pn or ({al} == 0.0 and {ah} > 0.0) else -_INF",
            f"{hi} = _inv({al}) if _pn or ({ah} == 0.0 and {al} < 0.0) else _INF",
            f"{lo} = _nextafter({lo}, -_INF); {hi} = _nextafter({hi}, _INF)",
            _whole_if_nan(lo, hi),
        ]
    if op == "sqrt":  # NumpyIntervals.sqrt; sqrt of a negative is NaN, then the whole line
        return [
            f"{lo} = _nextafter(_sqrt({_max(al, '0.0')}), -_INF)",
            f"{hi} = _nextafter(_sqrt({ah}), _INF) if {ah} >= 0.0 else _NAN",
            f"{lo} = {_max(lo, '0.0')}",
            _whole_if_nan(lo, hi),
        ]
    if op == "pow_int":  # NumpyIntervals.pow_int
        n = int(param)
        if n % 2 == 0:
            return [
                f"_a = abs({al}); _b = abs({ah})",
                f"_ml = 0.0 if ({al} <= 0.0 and {ah} >= 0.0) else {_min('_a', '_b')}",
                f"_mh = {_max('_a', '_b')}",
                *_pow_abs("_ml", n, False, lo),
                *_pow_abs("_mh", n, True, hi),
            ]
        return [
            f"if {al} >= 0.0:",
            *(f"    {line}" for line in _pow_abs(al, n, False, lo)),
            "else:",
            *(f"    {line}" for line in _pow_abs(f"(-{al})", n, True, "_p")),
            f"    {lo} = -_p",
            f"if {ah} >= 0.0:",
            *(f"    {line}" for line in _pow_abs(ah, n, True, hi)),
            "else:",
            *(f"    {line}" for line in _pow_abs(f"(-{ah})", n, False, "_p")),
            f"    {hi} = -_p",
            _whole_if_nan(lo, hi),
        ]
    bl, bh = f"l{args[1]}", f"h{args[1]}"
    if op == "max":
        return [f"{lo} = {_max(al, bl)}; {hi} = {_max(ah, bh)}"]
    if op == "min":
        return [f"{lo} = {_min(al, bl)}; {hi} = {_min(ah, bh)}"]
    if op == "add":
        return [
            f"{lo} = _nextafter({al} + {bl}, -_INF); {hi} = _nextafter({ah} + {bh}, _INF)",
            _whole_if_nan(lo, hi),
        ]
    if op == "mul":
        return [
            f"_p0 = {al} * {bl}; _p1 = {al} * {bh}; _p2 = {ah} * {bl}; _p3 = {ah} * {bh}",
            "if _p0 != _p0 or _p1 != _p1 or _p2 != _p2 or _p3 != _p3:",
            f"    {lo} = -_INF; {hi} = _INF",
            "else:",
            f"    _m0 = {_min('_p0', '_p1')}; _m1 = {_min('_p2', '_p3')}",
            f"    _x0 = {_max('_p0', '_p1')}; _x1 = {_max('_p2', '_p3')}",
            f"    {lo} = _nextafter({_min('_m0', '_m1')}, -_INF)",
            f"    {hi} = _nextafter({_max('_x0', '_x1')}, _INF)",
        ]
    raise ValueError(f"op: got {op!r}, expected one of {sorted(WRITTEN)}")


def _inv(x: float) -> float:
    """1 / x as numpy computes it (1 / +-0 = +-inf instead of an exception)."""
    return 1.0 / x if x else math.copysign(INF, x)


def _on_one_box(fn: Callable[..., Any], *ends: float) -> tuple[float, ...]:
    """A numpy backend method on one box: (lo, hi) or (lo, hi, smooth) as Python values."""
    with np.errstate(all="ignore"):
        out = fn(
            *(
                Interval(np.array([a]), np.array([b]))
                for a, b in zip(ends[::2], ends[1::2], strict=True)
            )
        )
    value, smooth = out if isinstance(out, tuple) and not isinstance(out, Interval) else (out, None)
    lo, hi = float(np.ravel(value.lo)[0]), float(np.ravel(value.hi)[0])
    if smooth is None:
        return lo, hi
    return lo, hi, bool(np.ravel(smooth)[0])


def scalar_source(program: Program) -> tuple[str, dict[str, Any]]:
    """The source of ``program``'s one-box float function and the globals it needs."""
    names: dict[str, Any] = {
        "_INF": INF,
        "_NAN": math.nan,
        "_nextafter": math.nextafter,
        "_sqrt": math.sqrt,
        "_sin": math.sin,
        "_cos": math.cos,
        "_ceil": math.ceil,
        "_floor": math.floor,
        "_ulp": math.ulp,
        "_inv": _inv,
        "_one_box": _on_one_box,
        "_ULPS": LIBM_ULPS,
        "_SLACK": PERIOD_SLACK,
        "_TWO_PI": 2.0 * np.pi,
        "_HALF_PI": np.pi / 2,
        "_PI": np.pi,
    }
    n_args = len(program.args)
    params = ", ".join(f"l{i}, h{i}" for i in range(n_args))
    body: list[str] = []
    for slot, (op, args, param) in enumerate(program.code, start=n_args):
        if op == "const":
            value = NumpyIntervals.const(param)
            names[f"_cl{slot}"], names[f"_ch{slot}"] = float(value.lo), float(value.hi)
            body.append(f"l{slot} = _cl{slot}; h{slot} = _ch{slot}")
        elif op in WRITTEN:
            body += _written(op, slot, args, param)
        else:
            names[f"_op_{op}"] = getattr(NumpyIntervals, op)
            operands = ", ".join(f"l{a}, h{a}" for a in args)
            target = f"l{slot}, h{slot}, s{slot}" if op in _SWITCHING else f"l{slot}, h{slot}"
            body.append(f"{target} = _one_box(_op_{op}, {operands})")
    outputs = ", ".join(f"l{o}, h{o}" for o in program.outputs)
    flags = ", ".join(
        " and ".join(f"s{d}" for d in deps) if deps else "True" for deps in program.switching
    )
    body.append(f"return ({outputs}, {flags})" if flags else f"return ({outputs},)")
    lines = [f"def one_box({params}):"] + [f"    {line}" for line in body]
    return "\n".join(lines) + "\n", names
