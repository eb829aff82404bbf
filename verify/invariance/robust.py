"""The exact worst case of hdot over the leader box, from the affine split.

hdot = c0 + k1 c1 + k2 c2 + b_u u_L + b_w w_L is affine in v_L, so its maximum over the box
|u_L| <= u_LM (or 0 <= u_L <= u_LM), |w_L| <= w_LM is attained at a vertex and equals
c0 + k1 c1 + k2 c2 + u_LM |b_u| (or u_LM max(b_u, 0)) + w_LM |b_w|. No sampling of v_L.
"""

from __future__ import annotations

import numpy as np
from viscert.models.numeric_forms import FloatArray
from viscert.models.parameters import LeaderBounds


def robust_margin(
    parts: tuple[FloatArray, ...], k1: float, k2: float, leader: LeaderBounds
) -> FloatArray:
    """max over the leader box of hdot, elementwise."""
    c0, c1, c2, b_u, b_w = parts
    u_term = np.maximum(b_u, 0.0) if leader.forward_only else np.abs(b_u)
    return c0 + k1 * c1 + k2 * c2 + leader.u_LM * u_term + leader.w_LM * np.abs(b_w)


def worst_input(
    parts: tuple[FloatArray, ...], leader: LeaderBounds
) -> tuple[FloatArray, FloatArray]:
    """A leader input (u_L, w_L) attaining :func:`robust_margin`, elementwise."""
    _, _, _, b_u, b_w = parts
    if leader.forward_only:
        u_L = np.where(b_u > 0.0, leader.u_LM, 0.0)
    else:
        u_L = np.where(b_u >= 0.0, leader.u_LM, -leader.u_LM)
    w_L = np.where(b_w >= 0.0, leader.w_LM, -leader.w_LM)
    return u_L, w_L
