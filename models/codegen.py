"""Numeric forms generated from the sympy model: numpy callables and CasADi Functions.

No formula is written here: every function translates a sympy expression tree. The
interval form lives with the interval arithmetic in :mod:`viscert.arithmetic.interval` and walks the
same trees.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, cast

import mpmath  # sympy's own dependency
import numpy as np
import sympy as sp
from viscert.models import symbols as s
from viscert.models.derivation_cache import cached
from viscert.models.numeric_forms import FloatArray, GeneratedFunction, numpy_wrap

if TYPE_CHECKING:  # CasADi is imported where a Function is built: ~0.4 s off every start-up
    import casadi as ca

__all__ = [
    "MPMATH_MODULES",
    "NUMPY_MODULES",
    "FloatArray",
    "generated_function",
    "mpmath_wrap",
    "numpy_wrap",
    "to_casadi",
    "to_numpy",
]


NUMPY_MODULES: list[object] = [{"wrap": numpy_wrap, "sign": np.sign}, "numpy"]


def mpmath_wrap(a: Any) -> Any:  # mpmath.mpf in, mpmath.mpf out (mpmath is untyped)
    """wrap(a) into (-pi, pi] for mpmath numbers; exact (a itself) where a already lies there."""
    if -mpmath.pi < a <= mpmath.pi:
        return a
    two_pi = 2 * mpmath.pi
    return mpmath.pi - mpmath.fmod(mpmath.fmod(mpmath.pi - a, two_pi) + two_pi, two_pi)


#: lambdify modules for multi-precision evaluation (falsifier re-checks near 0).
MPMATH_MODULES: list[object] = [{"wrap": mpmath_wrap, "sign": mpmath.sign}, "mpmath"]


def _lambdify_source(
    exprs: Sequence[sp.Expr], args: Sequence[sp.Symbol]
) -> tuple[str, dict[str, object]]:
    """lambdify's generated source and the globals it reads (numpy functions, wrap, pi...)."""
    import inspect

    fn = sp.lambdify(list(args), list(exprs), modules=NUMPY_MODULES, cse=True)
    names = fn.__code__.co_names
    return inspect.getsource(fn), {n: fn.__globals__[n] for n in names if n in fn.__globals__}


#: Largest integer numpy takes as an int64 operand (a footprint's exact rationals exceed it).
_INT64_SAFE = 2**62
#: Digits of the float literals that replace such constants in the float forms.
_FLOAT_DIGITS = 30


def _float_safe(expr: sp.Expr) -> sp.Expr:
    """``expr`` with its numbers as 30-digit floats if any rational exceeds int64.

    A footprint's vertices are exact rationals whose numerators and denominators reach 2^100;
    lambdify prints sqrt(<such an int>), which numpy refuses (an object array). The float form
    only needs the constant to double precision; the interval forms keep the exact tree.
    """

    def big(e: sp.Basic) -> bool:
        return any(
            abs(int(r.p)) > _INT64_SAFE or int(r.q) > _INT64_SAFE for r in e.atoms(sp.Rational)
        )

    if not big(expr):
        return expr
    constants = {
        sub: sp.Float(sp.N(sub, _FLOAT_DIGITS), _FLOAT_DIGITS)
        for sub in sp.preorder_traversal(expr)
        if sub.is_number and not sub.is_Float and big(sub)
    }
    return cast(sp.Expr, expr.xreplace(constants))  # the outermost constants replace first


def generated_function(exprs: Sequence[sp.Expr], args: Sequence[sp.Symbol]) -> GeneratedFunction:
    """The lambdified source of ``exprs`` and its globals, from the per-machine derivation cache.

    sympy's lambdify costs ~10 ms a call (cse, and numpy's namespace copied each time); the
    cached source and the few globals it names are exec'd instead: the same function.
    """
    exprs = [_float_safe(sp.sympify(e)) for e in exprs]
    name = ("to_numpy", tuple(sp.srepr(e) for e in exprs), tuple(sp.srepr(a) for a in args))
    source, namespace = cached(name, lambda: _lambdify_source(exprs, args))
    return GeneratedFunction(source, namespace)


def to_numpy(
    exprs: Sequence[sp.Expr], args: Sequence[sp.Symbol]
) -> Callable[..., tuple[FloatArray, ...]]:
    """A numpy callable f(*args) -> tuple of arrays, broadcasting over its inputs."""
    return generated_function(exprs, args).build()


def _casadi_wrap(a: ca.SX) -> ca.SX:
    import casadi as ca

    return math.pi - ca.fmod(ca.fmod(math.pi - a, 2 * math.pi) + 2 * math.pi, 2 * math.pi)


class _CasadiTranslator:
    """Walk a sympy tree and build the CasADi SX graph, sharing repeated subtrees."""

    def __init__(self, env: dict[sp.Symbol, ca.SX]) -> None:
        self.env = env
        self.memo: dict[sp.Expr, ca.SX] = {}

    def __call__(self, expr: sp.Expr) -> ca.SX:
        if expr in self.memo:
            return self.memo[expr]
        value = self._build(expr)
        self.memo[expr] = value
        return value

    def _build(self, e: sp.Expr) -> ca.SX:
        import casadi as ca

        if isinstance(e, sp.Symbol):
            return self.env[e]
        if e is sp.pi:
            return ca.SX(math.pi)
        if e.is_Number:
            return ca.SX(float(e))
        args = [self(cast(sp.Expr, a)) for a in e.args]
        if isinstance(e, sp.Add):
            return _fold(args, lambda a, b: a + b)
        if isinstance(e, sp.Mul):
            return _fold(args, lambda a, b: a * b)
        if isinstance(e, sp.Pow):
            base, exponent = args
            if e.exp == sp.Rational(1, 2):
                return ca.sqrt(base)
            if e.exp.is_Integer:
                n = int(e.exp)
                return base**n if n > 0 else 1 / base ** (-n)
            return base**exponent
        unary = {
            sp.sin: ca.sin,
            sp.cos: ca.cos,
            sp.tan: ca.tan,
            sp.Abs: ca.fabs,
            sp.sign: ca.sign,
            s.wrap: _casadi_wrap,
            sp.atan: ca.atan,
        }
        for func, impl in unary.items():
            if isinstance(e, func):
                return impl(args[0])
        if isinstance(e, sp.atan2):
            return ca.atan2(args[0], args[1])
        raise NotImplementedError(f"expression: got {e.func.__name__}, expected a supported node")


def _fold(args: list[ca.SX], op: Callable[[ca.SX, ca.SX], ca.SX]) -> ca.SX:
    out = args[0]
    for a in args[1:]:
        out = op(out, a)
    return out


def to_casadi(name: str, exprs: Sequence[sp.Expr], args: Sequence[sp.Symbol]) -> ca.Function:
    """A CasADi Function of scalar inputs ``args`` returning one scalar per expression.

    Vectorise with ``fn.map(n)`` (inputs become 1 x n rows).
    """
    import casadi as ca

    inputs = [ca.SX.sym(str(a)) for a in args]
    translate = _CasadiTranslator(dict(zip(args, inputs, strict=True)))
    outputs = [translate(sp.sympify(e)) for e in exprs]
    return ca.Function(
        name, inputs, outputs, [str(a) for a in args], [f"out{i}" for i in range(len(outputs))]
    )
