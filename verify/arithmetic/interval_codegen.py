"""The interval code generator: sympy trees -> a straight-line program of interval ops.

One translator walks the same trees as :mod:`viscert.models.codegen` (Add, Mul, Pow, Symbol,
Number, pi, sin, cos, tan, Abs, sign, atan2, sqrt, Max, Min, :class:`viscert.models.symbols.wrap`)
into a :class:`Program`, sharing repeated subtrees. The program runs on any backend with
the :class:`IntervalBackend` interface: :class:`viscert.arithmetic.interval.NumpyIntervals`
(vectorised
float64, the search) or :class:`viscert.arithmetic.arb.ArbIntervals` (python-flint arb,
the re-check). Each output also reports where it is *smooth* on the box: no sign()
switching, no wrap() jump and no atan2 branch cut inside it, the precondition of the
mean-value form.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from functools import cache
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, cast

from viscert.arithmetic.interval import plain_constant
from viscert.arithmetic.interval_kernel import SWITCHING, kernel

if TYPE_CHECKING:  # sympy only where a program is compiled: running one needs none
    import sympy as sp


@cache
def _unary() -> dict[type, str]:
    import sympy as sp
    from viscert.models import symbols as s

    return {sp.sin: "sin", sp.cos: "cos", sp.tan: "tan", sp.Abs: "abs", sp.sign: "sign"} | {
        s.wrap: "wrap"
    }


#: A program's constants without sympy (see :func:`viscert.arithmetic.interval.plain_constant`).
exact_constant = plain_constant


class IntervalBackend(Protocol):
    """Interval operations; each returns an enclosure of the exact image of its operands.

    A backend is a class of static methods (passed as the class itself, not an instance).
    """

    @staticmethod
    def const(value: int | Fraction | str | sp.Expr, /) -> Any: ...
    @staticmethod
    def add(a: Any, b: Any) -> Any: ...
    @staticmethod
    def neg(a: Any) -> Any: ...
    @staticmethod
    def mul(a: Any, b: Any) -> Any: ...
    @staticmethod
    def recip(a: Any) -> Any: ...
    @staticmethod
    def pow_int(a: Any, n: int) -> Any: ...
    @staticmethod
    def sqrt(a: Any) -> Any: ...
    @staticmethod
    def sin(a: Any) -> Any: ...
    @staticmethod
    def cos(a: Any) -> Any: ...
    @staticmethod
    def tan(a: Any) -> Any: ...
    @staticmethod
    def abs(a: Any) -> Any: ...
    @staticmethod
    def max(a: Any, b: Any) -> Any: ...
    @staticmethod
    def min(a: Any, b: Any) -> Any: ...
    @staticmethod
    def sign(a: Any) -> tuple[Any, Any]: ...
    @staticmethod
    def wrap(a: Any) -> tuple[Any, Any]: ...
    @staticmethod
    def atan2(y: Any, x: Any) -> tuple[Any, Any]: ...


class Instruction(NamedTuple):
    """``slot = op(*args)``; ``param``: the constant of ``const``, the exponent of ``pow_int``."""

    op: str
    args: tuple[int, ...]
    param: Any = None


@dataclass(frozen=True)
class Program:
    """Straight-line interval code for ``outputs`` as functions of ``args``.

    Slots 0..len(args)-1 hold the inputs; ``switching[i]`` lists the slots of the
    switching nodes output i depends on.
    """

    #: The names of the inputs (strings: a program holds no sympy object).
    args: tuple[str, ...]
    code: tuple[Instruction, ...]
    outputs: tuple[int, ...]
    switching: tuple[tuple[int, ...], ...]
    #: The backend operations the program uses.
    ops: frozenset[str] = frozenset()


class _Translator:
    """Walk sympy trees once, one slot per distinct subtree."""

    def __init__(self, args: Sequence[sp.Symbol]) -> None:
        self.args = tuple(args)
        self.slots: dict[Any, int] = {a: i for i, a in enumerate(self.args)}
        self.code: list[Instruction] = []
        self.depends: list[frozenset[int]] = [frozenset() for _ in self.args]

    def emit(self, key: Any, op: str, args: tuple[int, ...], param: Any = None) -> int:
        if key in self.slots:
            return self.slots[key]
        slot = len(self.args) + len(self.code)
        self.code.append(Instruction(op, args, param))
        deps = frozenset().union(*(self.depends[a] for a in args)) if args else frozenset()
        self.depends.append(deps | {slot} if op in SWITCHING else deps)
        self.slots[key] = slot
        return slot

    def __call__(self, e: sp.Expr) -> int:
        import sympy as sp

        if e in self.slots:
            return self.slots[e]
        if isinstance(e, sp.Symbol):
            raise ValueError(f"symbol: got {e}, expected one of {self.args}")
        if e is sp.pi or e.is_Number:
            return self.emit(e, "const", (), exact_constant(e))
        if isinstance(e, sp.Add):
            return self._fold(e, "add", [self(a) for a in e.args])
        if isinstance(e, sp.Mul):
            coeff, rest = e.as_coeff_Mul()
            if coeff == -1:
                return self.emit(e, "neg", (self(rest),))
            return self._fold(e, "mul", [self(a) for a in e.args])
        if isinstance(e, sp.Pow):
            return self._pow(e)
        if isinstance(e, sp.atan2):
            y, x = cast(sp.Expr, e.args[0]), cast(sp.Expr, e.args[1])
            return self.emit(e, "atan2", (self(y), self(x)))
        if isinstance(e, sp.atan):  # sympy folds atan2(y, c) with c > 0 into atan(y / c)
            return self.emit(e, "atan2", (self(e.args[0]), self(sp.Integer(1))))
        if isinstance(e, sp.Max | sp.Min):
            op = "max" if isinstance(e, sp.Max) else "min"
            return self._fold(e, op, [self(cast(sp.Expr, a)) for a in e.args])
        for func, op in _unary().items():
            if isinstance(e, func):
                return self.emit(e, op, (self(cast(sp.Expr, e.args[0])),))
        raise NotImplementedError(f"expression: got {e.func.__name__}, expected a supported node")

    def _fold(self, e: sp.Expr, op: str, slots: list[int]) -> int:
        out = slots[0]
        for i, slot in enumerate(slots[1:], start=1):
            key = e if i == len(slots) - 1 else (op, out, slot)
            out = self.emit(key, op, (out, slot))
        return out

    def _pow(self, e: sp.Pow) -> int:
        import sympy as sp

        exponent = cast(sp.Rational, e.exp)  # checked just below
        if not exponent.is_Rational or exponent.q not in (1, 2):
            raise NotImplementedError(f"exponent: got {exponent}, expected an integer or n/2")
        base = self(e.base)
        if exponent.q == 2:
            base = self.emit(("sqrt", base), "sqrt", (base,))
        n = abs(int(exponent.p))
        if n >= 2:
            base = self.emit(("pow", base, n), "pow_int", (base,), n)
        if exponent < 0:
            base = self.emit(("recip", base), "recip", (base,))
        self.slots[e] = base
        return base


def compile_program(exprs: Sequence[sp.Expr], args: Sequence[sp.Symbol]) -> Program:
    """Translate ``exprs`` (functions of ``args``) into one shared straight-line program."""
    import sympy as sp

    translate = _Translator(args)
    outputs = tuple(translate(sp.sympify(e)) for e in exprs)
    switching = tuple(tuple(sorted(translate.depends[o])) for o in outputs)
    code = tuple(translate.code)
    names = tuple(str(a) for a in translate.args)
    return Program(names, code, outputs, switching, frozenset(i.op for i in code))


#: An input of a linked step: (-1, i) is argument i of the linked program, (k, i) output i of
#: step k (an earlier one).
Ref = tuple[int, int]


def link(
    args: Sequence[str], steps: Sequence[tuple[Program, Sequence[Ref]]], outputs: Sequence[Ref]
) -> Program:
    """One program running ``steps`` in order, each a program fed with arguments or earlier
    outputs: its instructions are theirs, unchanged and in order (slots renumbered), so every
    value is computed exactly as the separate runs compute it, by ONE kernel call (per
    backend) instead of one per step. The switching dependencies are traced anew."""
    n_args = len(args)
    code: list[Instruction] = []
    produced: list[list[int]] = []

    def slot(ref: Ref) -> int:
        step, index = ref
        if step < 0:
            if not 0 <= index < n_args:
                raise ValueError(f"argument: got {index}, expected 0..{n_args - 1}")
            return index
        if not 0 <= step < len(produced):
            raise ValueError(f"step: got {step}, expected an earlier one (< {len(produced)})")
        return produced[step][index]

    for program, refs in steps:
        if len(refs) != len(program.args):
            raise ValueError(f"inputs: got {len(refs)}, expected {len(program.args)}")
        slots = [slot(r) for r in refs]
        for op, operands, param in program.code:
            code.append(Instruction(op, tuple(slots[a] for a in operands), param))
            slots.append(n_args + len(code) - 1)
        produced.append([slots[o] for o in program.outputs])
    depends: list[frozenset[int]] = [frozenset()] * n_args
    for index, (op, operands, _) in enumerate(code, start=n_args):
        deps = frozenset().union(*(depends[a] for a in operands))
        depends.append(deps | {index} if op in SWITCHING else deps)
    out = tuple(slot(r) for r in outputs)
    switching = tuple(tuple(sorted(depends[o])) for o in out)
    return Program(tuple(args), tuple(code), out, switching, frozenset(i.op for i in code))


def run(
    program: Program, backend: IntervalBackend, inputs: Sequence[Any]
) -> tuple[list[Any], list[Any]]:
    """Evaluate ``program`` on interval ``inputs`` (one per arg).

    Return (enclosures of the outputs, smooth flags of the outputs); a flag is True where
    no switching node of that output switches inside the box. Sound if the backend is.
    Runs the program's generated straight-line kernel
    (:mod:`viscert.arithmetic.interval_kernel`), which computes what :func:`interpret` does.
    """
    if len(inputs) != len(program.args):
        raise ValueError(f"inputs: got {len(inputs)}, expected {len(program.args)}")
    # cast: pyright sees this module under two names (verify.… and viscert.…), one Program each
    return kernel(cast(Any, program), cast(type, backend))(inputs)


def interpret(
    program: Program, backend: IntervalBackend, inputs: Sequence[Any]
) -> tuple[list[Any], list[Any]]:
    """:func:`run` by the op-by-op interpreter: the reference the kernels are tested against
    (and the baseline of the benchmark)."""
    if len(inputs) != len(program.args):
        raise ValueError(f"inputs: got {len(inputs)}, expected {len(program.args)}")
    values: list[Any] = list(inputs)
    append = values.append
    smooth: dict[int, Any] = {}
    ops = {op: getattr(backend, op) for op in program.ops}
    for slot, (op, args, param) in enumerate(program.code, start=len(program.args)):
        fn = ops[op]
        if op == "const":
            append(fn(param))
        elif op == "pow_int":
            append(fn(values[args[0]], param))
        elif op in SWITCHING:
            value, smooth[slot] = fn(*[values[a] for a in args])
            append(value)
        elif len(args) == 1:
            append(fn(values[args[0]]))
        else:
            append(fn(values[args[0]], values[args[1]]))
    flags = []
    for deps in program.switching:
        flag: Any = True
        for slot in deps:
            flag = flag & smooth[slot]
        flags.append(flag)
    return [values[o] for o in program.outputs], flags
