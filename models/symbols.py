"""The sympy symbols every model expression is written in.

State in the leader frame (7): Cartesian ``x, y, beta``; polar ``rho, theta, phi`` with
x = rho cos(theta), y = rho sin(theta) and phi = wrap(atan2(-y, -x) - beta) the bearing of L
seen from F. Scenario symbols carry the names of :meth:`Scenario.symbol_values`.
"""

from __future__ import annotations

from collections.abc import Mapping

import sympy as sp
from viscert.models.numeric_forms import SCENARIO_NAMES

#: The mapping sympy's ``subs`` is typed to take. Its key type is invariant, so a
#: ``dict[Symbol, Expr]`` is cast to it at the call (a stub limitation, not a runtime one).
SubsMap = Mapping[sp.Basic | complex, sp.Basic | complex]

x, y, beta = sp.symbols("x y beta", real=True)
rho = sp.Symbol("rho", positive=True)
theta, phi = sp.symbols("theta phi", real=True)

u_L, w_L = sp.symbols("u_L w_L", real=True)
u_F, w_F = sp.symbols("u_F w_F", real=True)

alpha = sp.Symbol("alpha", positive=True)
L_s = sp.Symbol("L_s", positive=True)
r_0 = sp.Symbol("r_0", positive=True)
r_d = sp.Symbol("r_d", positive=True)
u_LM = sp.Symbol("u_LM", positive=True)
w_LM = sp.Symbol("w_LM", nonnegative=True)
k1 = sp.Symbol("k1", positive=True)
k2 = sp.Symbol("k2", positive=True)
gamma = sp.Symbol("gamma", real=True)

CARTESIAN_STATE: tuple[sp.Symbol, ...] = (x, y, beta)
POLAR_STATE: tuple[sp.Symbol, ...] = (rho, theta, phi)
LEADER_INPUT: tuple[sp.Symbol, ...] = (u_L, w_L)
GAINS: tuple[sp.Symbol, ...] = (k1, k2)
_SCENARIO_SYMBOLS = {v.name: v for v in (alpha, L_s, r_0, r_d, u_LM, w_LM, k1, k2, gamma)}
#: Scenario constants, in the order the generated numeric functions take them (the order of
#: the names in the sympy-free :data:`viscert.models.numeric_forms.SCENARIO_NAMES`).
SCENARIO: tuple[sp.Symbol, ...] = tuple(_SCENARIO_SYMBOLS[name] for name in SCENARIO_NAMES)


class wrap(sp.Function):  # noqa: N801 - reads like the maths
    """wrap(a) = a reduced to (-pi, pi]; the identity on that interval."""

    is_real = True

    @classmethod
    def eval(cls, arg: sp.Expr) -> sp.Expr | None:
        if arg.is_number and arg.is_extended_real:
            if bool(-sp.pi < arg) and bool(arg <= sp.pi):
                return arg
            return arg - 2 * sp.pi * sp.ceiling((arg - sp.pi) / (2 * sp.pi))
        return None

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        # Derivative 1 away from the jump at odd multiples of pi.
        return sp.Integer(1)
