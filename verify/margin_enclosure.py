"""Enclosures of the robust margin over boxes of a face: natural and mean-value forms.

The robust margin m = c0 + k1 c1 + k2 c2 + u_LM |b_u| (u_LM max(b_u, 0) for a forward-only
leader) + w_LM |b_w| is the exact maximum of hdot over the leader box (verify.robust).
Over a box X with midpoint x_m it is enclosed twice and the two are intersected:

* natural: the interval extension of the parts, then of the formula above;
* mean value (Lebourg's theorem for Lipschitz functions): m(X) ⊆ m(x_m) + Σ_j S_j (X_j - x_mj),
  S_j = ∂c0/∂x_j + k1 ∂c1/∂x_j + k2 ∂c2/∂x_j + u_LM σ_u ∂b_u/∂x_j + w_LM σ_w ∂b_w/∂x_j with
  σ = sign(b) over X ([-1, 1] where b changes sign: Clarke's gradient of |.|) or
  (1 + sign(b_u))/2 for max(b_u, 0). Used only on boxes where every part is smooth (no sign
  switching, wrap jump or atan2 cut inside; the derivative of sign is then 0); elsewhere the
  natural form alone is used. Gradient singularities give infinite slopes, i.e. no gain
  but no loss of soundness.

The same code runs on both interval backends, so the float search and the arb re-check
compute the same enclosure.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
import sympy as sp

from models import symbols as s
from models.lie import AffineSplit
from verify.interval import Interval, NumpyIntervals, intersect, point
from verify.interval_arb import ArbInterval, ArbIntervals, arb_intersect
from verify.interval_codegen import IntervalBackend, Program, compile_program, run

_PARTS = sp.symbols("P_c0 P_c1 P_c2 P_bu P_bw", real=True)
_AT_MID = sp.Symbol("P_mid", real=True)
_GAINS = (s.k1, s.k2, s.u_LM, s.w_LM)


@dataclass(frozen=True)
class FacePrograms:
    """Interval programs of one face: the parts and, if available, their gradients."""

    free: tuple[sp.Symbol, ...]
    parts: Program
    #: Outputs ordered part-major: d(part i)/d(free j) at index i * len(free) + j.
    gradients: Program | None
    natural: Program
    mean_value: Program


@cache
def face_programs(split: AffineSplit, free: tuple[sp.Symbol, ...], forward_only: bool) -> FacePrograms:
    """Generate (once per face, law and leader kind) every program the enclosure needs."""
    args = free + s.SCENARIO
    parts = compile_program(split.parts(), args)
    try:
        grads = [
            sp.diff(p, v).replace(sp.DiracDelta, lambda *_: sp.Integer(0))
            for p in split.parts()
            for v in free
        ]
        gradients: Program | None = compile_program(grads, args)
    except NotImplementedError:
        gradients = None  # an unsupported node in a derivative: natural form only
    natural, mean_value = _margin_programs(len(free), forward_only)
    return FacePrograms(free, parts, gradients, natural, mean_value)


@cache
def _margin_programs(dim: int, forward_only: bool) -> tuple[Program, Program]:
    c0, c1, c2, b_u, b_w = _PARTS
    u_term = sp.Max(b_u, 0) if forward_only else sp.Abs(b_u)
    margin = c0 + s.k1 * c1 + s.k2 * c2 + s.u_LM * u_term + s.w_LM * sp.Abs(b_w)
    natural = compile_program([margin], _PARTS + _GAINS)
    grads = [[sp.Symbol(f"G_{i}_{j}", real=True) for j in range(dim)] for i in range(5)]
    box = sp.symbols(f"X_0:{dim}", real=True)
    mid = sp.symbols(f"M_0:{dim}", real=True)
    sigma_u = (1 + sp.sign(b_u)) / 2 if forward_only else sp.sign(b_u)
    weights = (1, s.k1, s.k2, s.u_LM * sigma_u, s.w_LM * sp.sign(b_w))
    terms = [
        sp.Add(*(w * grads[i][j] for i, w in enumerate(weights))) * (box[j] - mid[j])
        for j in range(dim)
    ]
    flat = tuple(g for row in grads for g in row)
    mean_value = compile_program(
        [_AT_MID + sp.Add(*terms)], _PARTS + flat + (_AT_MID,) + box + mid + _GAINS
    )
    return natural, mean_value


def _enclose(
    backend: IntervalBackend,
    programs: FacePrograms,
    box: Sequence[Any],
    mid: Sequence[Any],
    scenario: Sequence[Any],
    gains: Sequence[Any],
) -> tuple[Any, Any, Any, Any]:
    """(natural enclosure over box, mean-value enclosure, its validity, enclosure at mid)."""
    parts_box, smooth = run(programs.parts, backend, [*box, *scenario])
    parts_mid, _ = run(programs.parts, backend, [*mid, *scenario])
    (natural,), _ = run(programs.natural, backend, [*parts_box, *gains])
    (at_mid,), _ = run(programs.natural, backend, [*parts_mid, *gains])
    if programs.gradients is None:
        return natural, natural, False, at_mid
    grads, _ = run(programs.gradients, backend, [*box, *scenario])
    inputs = [*parts_box, *grads, at_mid, *box, *mid, *gains]
    (mean_value,), _ = run(programs.mean_value, backend, inputs)
    valid: Any = True
    for flag in smooth:
        valid = valid & flag
    return natural, mean_value, valid, at_mid


def enclose_float(
    programs: FacePrograms, lo: np.ndarray, hi: np.ndarray, scenario: Sequence[float], gains: Sequence[float]
) -> tuple[Interval, Interval]:
    """Enclosures of the robust margin over boxes [lo, hi] (n x d) and at their midpoints.

    Sound under outward rounding, up to libm's documented accuracy (LIBM_ULPS).
    """
    n = lo.shape[0]
    mid = 0.5 * (lo + hi)
    box = [Interval(lo[:, j], hi[:, j]) for j in range(lo.shape[1])]
    centre = [point(mid[:, j]) for j in range(lo.shape[1])]
    consts = [point(v) for v in scenario]
    natural, mean_value, valid, at_mid = _enclose(
        NumpyIntervals, programs, box, centre, consts, [point(g) for g in gains]
    )
    tight = intersect(natural, mean_value)
    valid = np.broadcast_to(valid, (n,))
    out = Interval(
        np.broadcast_to(np.where(valid, tight.lo, natural.lo), (n,)),
        np.broadcast_to(np.where(valid, tight.hi, natural.hi), (n,)),
    )
    return out, Interval(np.broadcast_to(at_mid.lo, (n,)), np.broadcast_to(at_mid.hi, (n,)))


def enclose_arb(
    programs: FacePrograms,
    box: Sequence[ArbInterval],
    mid: Sequence[ArbInterval],
    scenario: Sequence[ArbInterval],
    gains: Sequence[ArbInterval],
) -> tuple[ArbInterval, ArbInterval]:
    """Guaranteed enclosures of the robust margin over one box and at the point ``mid``."""
    natural, mean_value, valid, at_mid = _enclose(ArbIntervals, programs, box, mid, scenario, gains)
    return (arb_intersect(natural, mean_value) if valid else natural), at_mid
