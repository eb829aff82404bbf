"""Straight-line Python generated from an interval :class:`Program`: the fast path of ``run``.

The op-by-op interpreter (:func:`viscert.arithmetic.interval_codegen.interpret`) pays, per
instruction, a dispatch, a list append and, in :class:`viscert.arithmetic.interval.NumpyIntervals`,
an ``np.errstate`` context and an ``np.any`` (about 20 us of the ~25 us of a multiplication on a
few boxes). :func:`kernel` translates a program once into one Python function whose body is the
program itself, each slot a pair of local variables (lo, hi):

* for the numpy backend the frequent operations (const, add, neg, mul, abs, max, min, sign, sin
  and cos) are written out inline, with exactly the numpy calls of the backend's methods in order
  (one ``np.nextafter`` outwards after each rounded operation, NaN endpoints to the whole line),
  so the enclosures are bit for bit those of the interpreter; everything else (sqrt, recip,
  powers, tan, atan2, wrap, and any method a subclass overrides, such as
  :class:`viscert.arithmetic.face_lifting.FilippovIntervals`' sign) calls the backend's method;
* for any other backend (arb balls) every instruction is a direct call of the backend's method
  on local variables: the same operations as the interpreter, without its bookkeeping.

The whole numpy kernel runs under one ``np.errstate(all="ignore")`` (errstate changes warnings,
never values). tests/test_interval_kernel.py compares kernel and interpreter on random programs
and boxes, and both with dense point evaluations.
"""

from __future__ import annotations

import hashlib
import marshal
from collections.abc import Callable, Sequence
from types import CodeType
from typing import TYPE_CHECKING, Any

import numpy as np
from viscert.arithmetic.interval import (
    INF,
    LIBM_ULPS,
    PERIOD_SLACK,
    Interval,
    NumpyIntervals,
)
from viscert.models.derivation_cache import cached

if TYPE_CHECKING:  # the code generator imports this module (its fast path)
    from viscert.arithmetic.interval_codegen import Program

#: Nodes whose value may jump inside a box; their backend methods return (value, smooth).
SWITCHING = frozenset({"sign", "wrap", "atan2"})

#: Operations written out inline for the numpy backend (when the backend does not override them).
INLINE = frozenset({"const", "add", "neg", "mul", "abs", "max", "min", "sign", "sin", "cos"})

Kernel = Callable[[Sequence[Any]], tuple[list[Any], list[Any]]]

#: Kernels kept at most (the model's programs are a few dozen per law).
MAX_KERNELS = 4096

#: Generated kernels, by (id of the program, backend); the program is kept so its id stays valid.
_KERNELS: dict[tuple[int, type], tuple[Program, Kernel]] = {}


def _sanitised(lo: str, hi: str) -> list[str]:
    """NaN endpoints -> the whole line (as ``viscert.arithmetic.interval._sanitise``)."""
    return [
        f"_b = _isnan({lo}) | _isnan({hi})",
        "if _b.any():",
        f"    {lo} = _where(_b, -_INF, {lo}); {hi} = _where(_b, _INF, {hi})",
    ]


def _inline(op: str, out: int, args: tuple[int, ...]) -> list[str]:
    """Lines computing slot ``out`` as NumpyIntervals' method ``op`` does, bit for bit."""
    lo, hi = f"l{out}", f"h{out}"
    a_lo, a_hi = f"l{args[0]}", f"h{args[0]}"
    if op == "neg":
        return [f"{lo} = -{a_hi}; {hi} = -{a_lo}"]
    if op == "abs":
        return [
            f"{lo} = _where({a_lo} >= 0.0, {a_lo}, _where({a_hi} <= 0.0, -{a_hi}, 0.0))",
            f"{hi} = _maximum(_absolute({a_lo}), _absolute({a_hi}))",
        ]
    if op == "sign":
        return [
            f"{lo} = _where({a_lo} > 0.0, 1.0, _where({a_lo} == 0.0, 0.0, -1.0))",
            f"{hi} = _where({a_hi} < 0.0, -1.0, _where({a_hi} == 0.0, 0.0, 1.0))",
            f"s{out} = ({a_lo} > 0.0) | ({a_hi} < 0.0)",
        ]
    if op in _PERIODIC:
        return _inline_periodic(op, lo, hi, a_lo, a_hi)
    b_lo, b_hi = f"l{args[1]}", f"h{args[1]}"
    if op in ("max", "min"):
        fn = "_maximum" if op == "max" else "_minimum"
        return [f"{lo} = {fn}({a_lo}, {b_lo}); {hi} = {fn}({a_hi}, {b_hi})"]
    if op == "add":
        lines = [
            f"{lo} = _nextafter({a_lo} + {b_lo}, -_INF)",
            f"{hi} = _nextafter({a_hi} + {b_hi}, _INF)",
        ]
    elif op == "mul":
        lines = [
            f"_p0 = {a_lo} * {b_lo}; _p1 = {a_lo} * {b_hi}",
            f"_p2 = {a_hi} * {b_lo}; _p3 = {a_hi} * {b_hi}",
            f"{lo} = _nextafter(_minimum(_minimum(_p0, _p1), _minimum(_p2, _p3)), -_INF)",
            f"{hi} = _nextafter(_maximum(_maximum(_p0, _p1), _maximum(_p2, _p3)), _INF)",
        ]
    else:
        raise ValueError(f"op: got {op!r}, expected one of {sorted(INLINE)}")
    return lines  # NaN endpoints: the caller's deferred sanitising (see PROPAGATING)


#: sin and cos: (numpy function, where the maximum is, where the minimum is), as in
#: ``viscert.arithmetic.interval.NumpyIntervals``.
_PERIODIC = {"sin": ("_sin", "_HALF_PI", "-_HALF_PI"), "cos": ("_cos", "0.0", "_PI")}


def _inline_periodic(op: str, lo: str, hi: str, a_lo: str, a_hi: str) -> list[str]:
    """``viscert.arithmetic.interval._periodic`` written out: the endpoint values widened by
    LIBM_ULPS ulps and one nextafter, then -1 / 1 where a minimum / maximum may lie inside
    (an integer k with offset + 2 pi k in the box, PERIOD_SLACK periods of slack)."""
    fn, max_at, min_at = _PERIODIC[op]

    def contains(offset: str) -> str:
        k_lo = f"_ceil(({a_lo} - {offset}) / _TWO_PI - _SLACK)"
        k_hi = f"_floor(({a_hi} - {offset}) / _TWO_PI + _SLACK)"
        return f"~({k_lo} > {k_hi})"

    return [
        f"_f0 = {fn}({a_lo}); _f1 = {fn}({a_hi})",
        "_wl = _minimum(_f0, _f1); _wh = _maximum(_f0, _f1)",
        "_wl = _where(_isinf(_wl), _wl, _wl - _ULPS * _spacing(_absolute(_wl)))",
        "_wh = _where(_isinf(_wh), _wh, _wh + _ULPS * _spacing(_absolute(_wh)))",
        "_wl = _nextafter(_wl, -_INF); _wh = _nextafter(_wh, _INF)",
        *_sanitised("_wl", "_wh"),
        f"_wide = ~({a_hi} - {a_lo} < _TWO_PI)",
        f"{lo} = _where(_wide | {contains(min_at)}, -1.0, _wl)",
        f"{hi} = _where(_wide | {contains(max_at)}, 1.0, _wh)",
        f"{lo} = _minimum(_maximum({lo}, -1.0), 1.0); {hi} = _minimum(_maximum({hi}, -1.0), 1.0)",
    ]


#: Inline operations through which a NaN endpoint propagates to a NaN endpoint (IEEE: NaN op x
#: is NaN; np.minimum / np.maximum / np.nextafter propagate NaN). Their outputs are sanitised
#: (NaN -> the whole line) only where a non-propagating operation or an output reads them: the
#: same result as sanitising after each, because the whole line through add, neg or mul is the
#: whole line again (inf - inf and 0 * inf are NaN), and saves four numpy calls per operation.
PROPAGATING = frozenset({"add", "mul", "neg"})


def _inlined_ops(backend: type) -> frozenset[str]:
    """The INLINE ops whose method in ``backend`` is NumpyIntervals' own (not overridden)."""
    if not (isinstance(backend, type) and issubclass(backend, NumpyIntervals)):
        return frozenset()
    return frozenset(op for op in INLINE if getattr(backend, op) is getattr(NumpyIntervals, op))


def kernel_source(program: Program, backend: type) -> tuple[str, dict[str, Any]]:
    """The Python source of ``program``'s kernel for ``backend`` and the globals it needs."""
    numpy_slots = isinstance(backend, type) and issubclass(backend, NumpyIntervals)
    if not numpy_slots:
        from viscert.arithmetic.arb import ArbIntervals

        if backend is ArbIntervals:  # endpoints as locals (viscert.arithmetic.arb_kernel)
            from viscert.arithmetic.arb_kernel import arb_kernel_source

            return arb_kernel_source(program)
    inline = _inlined_ops(backend)
    n_args = len(program.args)
    names: dict[str, Any] = {
        "_isnan": np.isnan,
        "_where": np.where,
        "_maximum": np.maximum,
        "_minimum": np.minimum,
        "_absolute": np.abs,
        "_nextafter": np.nextafter,
        "_INF": INF,
        "_Interval": Interval,
        "_errstate": np.errstate,
        "_sin": np.sin,
        "_cos": np.cos,
        "_ceil": np.ceil,
        "_floor": np.floor,
        "_isinf": np.isinf,
        "_spacing": np.spacing,
        "_ULPS": LIBM_ULPS,
        "_SLACK": PERIOD_SLACK,
        "_TWO_PI": 2.0 * np.pi,
        "_HALF_PI": np.pi / 2,
        "_PI": np.pi,
    }
    body: list[str] = []
    if numpy_slots:
        body += [f"l{i}, h{i} = inputs[{i}]" for i in range(n_args)]
    else:
        body += [f"v{i} = inputs[{i}]" for i in range(n_args)]
    dirty: set[int] = set()  # slots that may hold a NaN endpoint not yet sanitised
    for slot, (op, args, param) in enumerate(program.code, start=n_args):
        if op in inline and op in PROPAGATING:
            body += _inline(op, slot, args)
            if op != "neg" or args[0] in dirty:
                dirty.add(slot)
            continue
        for a in sorted(dirty.intersection(args)):
            body += _sanitised(f"l{a}", f"h{a}")
            dirty.discard(a)
        if op in inline:
            if op == "const":
                value = backend.const(param)
                names[f"_cl{slot}"], names[f"_ch{slot}"] = value.lo, value.hi
                body.append(f"l{slot} = _cl{slot}; h{slot} = _ch{slot}")
            else:
                body += _inline(op, slot, args)
            continue
        fn = f"_op_{op}"
        names[fn] = getattr(backend, op)
        if op == "const":
            names[f"_c{slot}"] = backend.const(param)
            call = f"_c{slot}"
        elif numpy_slots:
            operands = ", ".join(f"_Interval(l{a}, h{a})" for a in args)
            call = f"{fn}({operands}, {param})" if op == "pow_int" else f"{fn}({operands})"
        else:
            operands = ", ".join(f"v{a}" for a in args)
            call = f"{fn}({operands}, {param})" if op == "pow_int" else f"{fn}({operands})"
        target = f"l{slot}, h{slot}" if numpy_slots else f"v{slot}"
        if op in SWITCHING:
            body.append(
                f"({target}), s{slot} = {call}" if numpy_slots else f"{target}, s{slot} = {call}"
            )
        else:
            body.append(f"{target} = {call}")
    for o in sorted(dirty.intersection(program.outputs)):
        body += _sanitised(f"l{o}", f"h{o}")
    if numpy_slots:
        outputs = ", ".join(f"_Interval(l{o}, h{o})" for o in program.outputs)
    else:
        outputs = ", ".join(f"v{o}" for o in program.outputs)
    flags = ", ".join(
        " & ".join(f"s{d}" for d in deps) if deps else "True" for deps in program.switching
    )
    body.append(f"return [{outputs}], [{flags}]")
    if numpy_slots:
        lines = ["def kernel(inputs):", '    with _errstate(all="ignore"):']
        lines += [f"        {line}" for line in body]
    else:
        lines = ["def kernel(inputs):"] + [f"    {line}" for line in body]
    return "\n".join(lines) + "\n", names


def _compiled(source: str) -> CodeType:
    """``compile(source)``, from the per-machine derivation cache (compiling the kernels of one
    law takes ~0.1-0.3 s, a third of a command's start-up); keyed by the source itself."""
    digest = hashlib.sha256(source.encode()).hexdigest()

    def build() -> bytes:
        return marshal.dumps(compile(source, "<interval kernel>", "exec"))

    return marshal.loads(cached(("interval kernel", digest), build))


def kernel(program: Program, backend: type) -> Kernel:
    """The generated kernel of ``program`` on ``backend`` (built once per program and backend).

    ``kernel(program, backend)(inputs)`` returns what
    :func:`viscert.arithmetic.interval_codegen.interpret` returns, with the same values.
    """
    key = (id(program), backend)
    found = _KERNELS.get(key)
    if found is not None and found[0] is program:
        return found[1]
    source, names = kernel_source(program, backend)
    scope = dict(names)
    exec(_compiled(source), scope)
    fn: Kernel = scope["kernel"]
    if len(_KERNELS) >= MAX_KERNELS:  # programs made on the fly (tests): bound the memory
        _KERNELS.clear()
    _KERNELS[key] = (program, fn)
    return fn


#: One-box float functions (:mod:`viscert.arithmetic.interval_scalar`), by id of the program.
_ONE_BOX: dict[int, tuple[Program, Callable[..., tuple[Any, ...]]]] = {}


def one_box(program: Program) -> Callable[..., tuple[Any, ...]]:
    """``program`` on the float endpoints of ONE box, as NumpyIntervals computes it: called
    ``f(lo_0, hi_0, lo_1, hi_1, ...)``, it returns (lo, hi) of every output, then the smooth
    flag of every output (built once per program; see
    :func:`viscert.arithmetic.interval_scalar.scalar_source`)."""
    found = _ONE_BOX.get(id(program))
    if found is not None and found[0] is program:
        return found[1]
    from viscert.arithmetic.interval_scalar import scalar_source

    source, names = scalar_source(program)
    scope = dict(names)
    exec(_compiled(source), scope)
    fn = scope["one_box"]
    if len(_ONE_BOX) >= MAX_KERNELS:
        _ONE_BOX.clear()
    _ONE_BOX[id(program)] = (program, fn)
    return fn
