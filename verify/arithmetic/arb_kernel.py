"""Straight-line code of an interval program on arb endpoints: the re-check's fast path.

The arb re-check of every float-proved box runs each program through
:class:`viscert.arithmetic.arb.ArbIntervals`, one Python call per operation that builds an
:class:`~viscert.arithmetic.arb.ArbInterval` (a NamedTuple) and reads its fields back; on the
line-of-sight-without-feed-forward certificate that bookkeeping is a large share of it.
:func:`arb_kernel_source` writes the program with each slot as two local arb numbers (lo, hi):
add, neg, abs, max, min and the sign cases of mul inline (mul's four-product hull through
:func:`mul_ends`), every other operation through the backend's own method. Each line
performs exactly the arb operations of the backend method it replaces, in the same order and
on the same objects (the "both operands are points" test of mul is an identity test), so the
enclosures are the backend's, bit for bit (tests/test_interval_kernel.py compares them with
the interpreter).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from flint import arb
from viscert.arithmetic.arb import _ZERO, ArbInterval, ArbIntervals, hull

if TYPE_CHECKING:
    from viscert.arithmetic.interval_codegen import Program

#: Operations returning (value, smooth).
_SWITCHING = frozenset({"sign", "wrap", "atan2"})


def mul_ends(al: arb, ah: arb, bl: arb, bh: arb) -> tuple[arb, arb]:
    """:meth:`ArbIntervals.mul` on endpoints: the same sign cases, the same products."""
    if al is ah and bl is bh:  # two points
        p = al * bl
        return p.lower(), p.upper()
    if al >= _ZERO:
        if bl >= _ZERO:
            return (al * bl).lower(), (ah * bh).upper()
        if bh <= _ZERO:
            return (ah * bl).lower(), (al * bh).upper()
        if bl < _ZERO and bh > _ZERO:
            return (ah * bl).lower(), (ah * bh).upper()
    elif ah <= _ZERO:
        if bl >= _ZERO:
            return (al * bh).lower(), (ah * bl).upper()
        if bh <= _ZERO:
            return (ah * bh).lower(), (al * bl).upper()
        if bl < _ZERO and bh > _ZERO:
            return (al * bh).lower(), (al * bl).upper()
    elif al < _ZERO and ah > _ZERO:
        if bl >= _ZERO:
            return (al * bh).lower(), (ah * bh).upper()
        if bh <= _ZERO:
            return (ah * bl).lower(), (al * bl).upper()
    out = hull(al * bl, al * bh, ah * bl, ah * bh)
    return out.lo, out.hi


def _inline_mul(lo: str, hi: str, al: str, ah: str, bl: str, bh: str) -> list[str]:
    """:func:`mul_ends` written out (the same tests in the same order, the same products)."""

    def ends(x: str, y: str) -> str:
        return f"{lo} = ({x}).lower(); {hi} = ({y}).upper()"

    whole = f"{lo}, {hi} = _mul({al}, {ah}, {bl}, {bh})"  # the four-product hull: mul_ends
    return [
        f"if {al} is {ah} and {bl} is {bh}:",
        f"    _p = {al} * {bl}; {lo} = _p.lower(); {hi} = _p.upper()",
        f"elif {al} >= _ZERO:",
        f"    if {bl} >= _ZERO: {ends(f'{al} * {bl}', f'{ah} * {bh}')}",
        f"    elif {bh} <= _ZERO: {ends(f'{ah} * {bl}', f'{al} * {bh}')}",
        f"    elif {bl} < _ZERO and {bh} > _ZERO: {ends(f'{ah} * {bl}', f'{ah} * {bh}')}",
        f"    else: {whole}",
        f"elif {ah} <= _ZERO:",
        f"    if {bl} >= _ZERO: {ends(f'{al} * {bh}', f'{ah} * {bl}')}",
        f"    elif {bh} <= _ZERO: {ends(f'{ah} * {bh}', f'{al} * {bl}')}",
        f"    elif {bl} < _ZERO and {bh} > _ZERO: {ends(f'{al} * {bh}', f'{al} * {bl}')}",
        f"    else: {whole}",
        f"elif {al} < _ZERO and {ah} > _ZERO:",
        f"    if {bl} >= _ZERO: {ends(f'{al} * {bh}', f'{ah} * {bh}')}",
        f"    elif {bh} <= _ZERO: {ends(f'{ah} * {bl}', f'{al} * {bl}')}",
        f"    else: {whole}",
        f"else: {whole}",
    ]


def _inline(op: str, slot: int, args: tuple[int, ...]) -> list[str] | None:
    """Lines for ``op`` written out (as ArbIntervals' method computes it), or None."""
    lo, hi = f"l{slot}", f"h{slot}"
    al, ah = f"l{args[0]}", f"h{args[0]}"
    if op == "neg":
        return [f"{lo} = -{ah}; {hi} = -{al}"]
    if op == "abs":
        return [
            f"if {al} >= _ZERO: {lo} = {al}; {hi} = {ah}",
            f"elif {ah} <= _ZERO: {lo} = -{ah}; {hi} = -{al}",
            f"else: {lo} = _ZERO; {hi} = (-{al}).max({ah})",
        ]
    if op not in ("add", "mul", "max", "min"):
        return None
    bl, bh = f"l{args[1]}", f"h{args[1]}"
    if op == "add":
        return [f"{lo} = ({al} + {bl}).lower(); {hi} = ({ah} + {bh}).upper()"]
    if op == "mul":
        return _inline_mul(lo, hi, al, ah, bl, bh)
    fn = "max" if op == "max" else "min"
    return [f"{lo} = {al}.{fn}({bl}); {hi} = {ah}.{fn}({bh})"]


def arb_kernel_source(program: Program) -> tuple[str, dict[str, Any]]:
    """The source of ``program``'s arb kernel (``kernel(inputs)``, as the interpreter's
    ``interpret(program, ArbIntervals, inputs)``) and the globals it needs."""
    names: dict[str, Any] = {"_AI": ArbInterval, "_ZERO": _ZERO, "_mul": mul_ends}
    n_args = len(program.args)
    body = [f"l{i}, h{i} = inputs[{i}]" for i in range(n_args)]
    for slot, (op, args, param) in enumerate(program.code, start=n_args):
        if op == "const":
            value = ArbIntervals.const(param)
            names[f"_cl{slot}"], names[f"_ch{slot}"] = value.lo, value.hi
            body.append(f"l{slot} = _cl{slot}; h{slot} = _ch{slot}")
            continue
        lines = _inline(op, slot, args)
        if lines is not None:
            body += lines
            continue
        names[f"_op_{op}"] = getattr(ArbIntervals, op)
        operands = ", ".join(f"_AI(l{a}, h{a})" for a in args)
        call = f"_op_{op}({operands}, {param})" if op == "pow_int" else f"_op_{op}({operands})"
        if op in _SWITCHING:
            body.append(f"(l{slot}, h{slot}), s{slot} = {call}")
        else:
            body.append(f"l{slot}, h{slot} = {call}")
    outputs = ", ".join(f"_AI(l{o}, h{o})" for o in program.outputs)
    flags = ", ".join(
        " & ".join(f"s{d}" for d in deps) if deps else "True" for deps in program.switching
    )
    body.append(f"return [{outputs}], [{flags}]")
    return "\n".join(["def kernel(inputs):"] + [f"    {line}" for line in body]) + "\n", names
