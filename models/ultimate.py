"""The ultimate set U = {|phi| <= phi_u, |rho - r_d| <= e_u} and the regions that lead into it.

Theorem 1 of the paper claims F enters a ball B(r_d, eps_r) with eps_r > |w_L| / sqrt(k1 k2);
that bound has no length in it (rad/s over 1/s), so it cannot be a radius. viscert instead
certifies a box U in (phi, e = rho - r_d) with the same machinery as K:

- *invariance*: on each face of U the face's h strictly decreases (faces ``U:phi+``,
  ``U:phi-``, ``U:e+``, ``U:e-``);
- *attraction*: in the shells of K outside U the distance to U strictly decreases
  (``shell:phi+`` / ``shell:phi-``: |phi| decreases wherever phi_u <= |phi| <= alpha;
  ``shell:e+`` / ``shell:e-``: |e| decreases wherever |phi| <= phi_u and e_u <= |e|), so with
  K invariant every trajectory reaches U (a strictly negative rate bounded away from 0 on a
  compact shell gives a finite entry time).

For the line-of-sight law the radial part of the follower's offset from r_d_vec is e, so
eps_r = e_u.
"""

from __future__ import annotations

from functools import cache

import sympy as sp
from viscert.models import symbols as s
from viscert.models.visibility import FRONT, Constraint, Face

#: Fraction along the range interval of a shell: rho = lo + frac (hi - lo).
frac = sp.Symbol("frac", real=True)
#: Symbolic half widths of U, for searching a candidate before certifying numbers.
phi_u_sym = sp.Symbol("phi_u", positive=True)
e_u_sym = sp.Symbol("e_u", positive=True)


def _float(value: float | sp.Expr) -> sp.Expr:
    """Exact sympy value of a float (all 53 bits), symbols unchanged."""
    return value if isinstance(value, sp.Expr) else sp.Float(value, 17)


@cache
def ultimate_faces(phi_u: float | sp.Expr, e_u: float | sp.Expr) -> tuple[Face, ...]:
    """Faces of U for numeric phi_u, e_u (each face's h is 0 on it, < 0 inside U)."""
    pu, eu = _float(phi_u), _float(e_u)
    rho_range = (s.rho, s.r_d - eu, s.r_d + eu)
    phi_range = (s.phi, -pu, pu)
    theta_range = (s.theta, -sp.pi, sp.pi)
    faces = []
    for sign, label in ((1, "+"), (-1, "-")):
        faces.append(
            Face(
                name=f"U:phi{label}",
                constraint=Constraint.BEARING_BOUND,
                h=sign * s.phi - pu,
                fixed=((s.phi, sign * pu),),
                free=(rho_range, theta_range),
            )
        )
        faces.append(
            Face(
                name=f"U:e{label}",
                constraint=Constraint.RANGE_BOUND,
                h=sign * (s.rho - s.r_d) - eu,
                fixed=((s.rho, s.r_d + sign * eu),),
                free=(phi_range, theta_range),
            )
        )
    return tuple(faces)


@cache
def attraction_shells(phi_u: float | sp.Expr, e_u: float | sp.Expr) -> tuple[Face, ...]:
    """Regions of K outside U where the distance to U must strictly decrease.

    Each "face" here is a 3-D region (frac, theta, phi) with rho = lo + frac (hi - lo);
    its h is the quantity that must decrease (|phi| or |e|), so the same Lie-derivative
    machinery applies.
    """
    pu, eu = _float(phi_u), _float(e_u)
    theta_range = (s.theta, -sp.pi, sp.pi)
    frac_range = (frac, sp.Integer(0), sp.Integer(1))
    rho_lo, rho_hi = 2 * s.r_0, FRONT / sp.cos(s.phi)
    shells = []
    for sign, label in ((1, "+"), (-1, "-")):
        shells.append(
            Face(
                name=f"shell:phi{label}",
                constraint=Constraint.BEARING_BOUND,
                h=sign * s.phi,
                fixed=((s.rho, rho_lo + frac * (rho_hi - rho_lo)),),
                free=(
                    frac_range,
                    theta_range,
                    (s.phi, pu, s.alpha) if sign > 0 else (s.phi, -s.alpha, -pu),
                ),
            )
        )
    far_lo, far_hi = s.r_d + eu, rho_hi
    near_lo, near_hi = rho_lo, s.r_d - eu
    for label, sign, lo, hi in (("+", 1, far_lo, far_hi), ("-", -1, near_lo, near_hi)):
        shells.append(
            Face(
                name=f"shell:e{label}",
                constraint=Constraint.RANGE_BOUND,
                h=sign * (s.rho - s.r_d),
                fixed=((s.rho, lo + frac * (hi - lo)),),
                free=(frac_range, theta_range, (s.phi, -pu, pu)),
            )
        )
    return tuple(shells)
