"""The dipolar vector field (10)-(11) that the follower aligns with."""

from __future__ import annotations

import sympy as sp

#: lambda in (10); the paper uses 3 throughout, which gives (11).
DIPOLE_LAMBDA = 3


def dipolar_field(r1: sp.Matrix, p: sp.Matrix, lam: int = DIPOLE_LAMBDA) -> sp.Matrix:
    """(10): F(r1) = lambda (p . r1) r1 - p (r1 . r1).

    Integral lines converge to r1 = 0 with the direction of p; F vanishes only at r1 = 0,
    where its direction (and so varphi) is undefined -- the singular point of the fixed law.
    """
    return lam * (p.dot(r1)) * r1 - p * (r1.dot(r1))
