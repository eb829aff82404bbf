"""The follower's path after the exit point E of a corner turn: the tractrix of L's lane.

Frame of :mod:`viscert.models.turning` (L's frame at t*, right turn). At E the leader heads -y
and runs straight down its lane x = x_E; the follower is the paper's trailer, so it follows
the tractrix of that line. At E the link F->L makes the angle gamma = asin(r_d / R_L) with L's
heading (CF is perpendicular to FL, CL to L's heading), F sits r_d sin(gamma) on the inner side.
With s the distance L has run past E and psi the angle of the link to the lane,

    tan(psi/2) = tan(gamma/2) exp(-s / r_d),   F = E + (-r_d sin psi, r_d cos psi - s),

(r_d psi' + s' sin psi = 0: F moves along the link). F moves at speed cos(psi) <= 1 per unit
of s, right and down monotonically, towards the lane. For the bearings |phi| <= phi_max the
exit points form the arc E(phi) = (R_L (1 + sin(phi - gamma)), -R_L cos(phi - gamma)), the same
tractrix translated.

The clearance is the distance to the ray {x = a, y <= b} (the edge of the inflated corner
facing cell i+1, as :func:`viscert.models.turning.follower_clearance` uses it) minus r_0. Its
minimum over the swept family (phi, s) lies on the family's boundary: the tractrices of
phi = +-phi_max, the exit curve s = 0 (an arc, exact in ``turning``) and the fold where the
tractrix is tangent to the exit arc, psi = phi - gamma + pi/2. The distance along each curve
has no closed-form minimiser (the log), so it is bounded from below chord by chord with the
curve's second derivative (:func:`chord_lower_bound`): a proof up to float64 rounding, not a
sample. In s, a tractrix has |p''| = sin(psi) / r_d <= 1 / R_L (p' = cos psi (sin psi,
-cos psi), psi' = -sin psi / r_d); the fold adds |E''| <= R_L sin psi (sin psi + cos psi) / r_d^2
<= sqrt(2) / r_d (phi' = psi' there, sin gamma = r_d / R_L). Far down the lane every point
is clear by half the lane margin (``tail``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
#: Points along one curve: (x, y) at the lane distances s (rows: one R_L each).
Curve = Callable[[FloatArray], tuple[FloatArray, FloatArray]]

#: Chords along one curve (the bound loses accel h^2 / 8, h = length / SEGMENTS).
SEGMENTS = 64


def ray_distance(x: FloatArray, y: FloatArray, a: float, b: float) -> FloatArray:
    """Exact distance of (x, y) to the ray {x = a, y <= b}; 1-Lipschitz."""
    return np.where(y <= b, np.abs(x - a), np.hypot(x - a, y - b))


def link_angle(gam: FloatArray, s: FloatArray, rd: float) -> FloatArray:
    """psi(s): the angle of the link F->L to the lane after L ran s past E (from psi = gamma)."""
    return 2.0 * np.arctan(np.tan(gam / 2.0) * np.exp(-s / rd))


def lane_distance(gam: FloatArray, psi: FloatArray, rd: float) -> FloatArray:
    """s(psi), the inverse of :func:`link_angle` (psi in (0, gamma]; psi = 0 gives inf)."""
    with np.errstate(divide="ignore"):
        return rd * np.log(np.tan(gam / 2.0) / np.tan(psi / 2.0))


def exit_point(R: FloatArray, gam: FloatArray, phi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """E(phi): where L leaves its circle, C = R_L e(phi - gamma - pi/2) plus (R_L, 0)."""
    return R * (1.0 + np.sin(phi - gam)), -R * np.cos(phi - gam)


def lane_margin(R: FloatArray, gam: FloatArray, phi_max: float, d: float) -> FloatArray:
    """min over |phi| <= phi_max of x_E - d: L's lane clear of the inflated corner (>= 0)."""
    return R * (1.0 + np.sin(np.maximum(-phi_max - gam, -np.pi / 2))) - d


def chord_ray_distance(x: FloatArray, y: FloatArray, a: float, b: float) -> FloatArray:
    """Lower bounds (exact unless 0) of min over each chord [p_k, p_k+1] of the ray distance.

    The ray distance is convex along the chord: its minimum is at an end, at a crossing of the
    ray (0), or where it is the distance to the apex (a, b), which is >= dist(apex, chord).
    """
    f = ray_distance(x, y, a, b)
    x0, y0, x1, y1 = x[:, :-1], y[:, :-1], x[:, 1:], y[:, 1:]
    ex, ey = x1 - x0, y1 - y0
    t = np.clip(((a - x0) * ex + (b - y0) * ey) / np.maximum(ex * ex + ey * ey, 1e-300), 0, 1)
    apex = np.hypot(x0 + t * ex - a, y0 + t * ey - b)
    ends = np.minimum(f[:, :-1], f[:, 1:])
    sides = (x0 - a) * (x1 - a) <= 0
    tc = np.where(ex != 0, (a - x0) / np.where(ex != 0, ex, 1.0), 0.0)
    crosses = sides & (y0 + np.clip(tc, 0, 1) * ey <= b)
    return np.where(crosses, 0.0, np.minimum(ends, apex))


def chord_lower_bound(
    curve: Curve, s0: FloatArray, s1: FloatArray, accel: FloatArray, a: float, b: float
) -> FloatArray:
    """A lower bound of min over s in [s0, s1] of ray_distance(curve(s)), per row.

    With |d^2 p / ds^2| <= ``accel`` the curve is within accel h^2 / 8 of its linear
    interpolation on a segment of length h (each direction u: u.p is a scalar with second
    derivative <= accel), and the ray distance is 1-Lipschitz: a second-order bound, exact up
    to that term and float64 rounding. Rows with s1 < s0 (no such curve) give inf.
    """
    empty = ~(s1 >= s0)
    s0, s1 = np.where(empty, 0.0, s0), np.where(empty, 0.0, s1)
    s = s0[:, None] + (s1 - s0)[:, None] * np.linspace(0.0, 1.0, SEGMENTS + 1)[None, :]
    x, y = curve(s)
    chords = chord_ray_distance(x, y, a, b).min(axis=1)
    h = (s1 - s0) / SEGMENTS
    return np.where(empty, np.inf, chords - accel * h * h / 8.0)


def tractrix_clearance(
    R: FloatArray, rd: float, phi_max: float, a: float, b: float, r0: float, d: float
) -> FloatArray:
    """Lower bound of min over |phi| <= phi_max, s >= 0 of dist(F, ray) - r0 (module docstring).

    Where the lane margin is <= 0 the result is -inf: F's tractrix then tends to a line within
    r0 of the ray, so no positive clearance holds (and the turn is unsafe anyway).
    """
    R = np.asarray(R, dtype=float)
    gam = np.arcsin(rd / R)
    lane = lane_margin(R, gam, phi_max, d)
    # tail: every tractrix has x_F >= x_E - r_d sin psi(s) >= d + lane - r_d sin psi(s)
    psi_tail = np.arcsin(np.clip(lane / (2.0 * rd), 0.0, 1.0))
    s_tail = np.where(psi_tail >= gam, 0.0, lane_distance(gam, np.maximum(psi_tail, 1e-300), rd))
    g = gam[:, None]
    zero = np.zeros_like(R)

    def along(phi: float) -> Curve:
        def curve(s: FloatArray) -> tuple[FloatArray, FloatArray]:
            psi = link_angle(g, s, rd)
            ex, ey = exit_point(R[:, None], g, np.full_like(s, phi))
            return ex - rd * np.sin(psi), ey + rd * np.cos(psi) - s

        return curve

    def fold(s: FloatArray) -> tuple[FloatArray, FloatArray]:
        psi = link_angle(g, s, rd)
        ex, ey = exit_point(R[:, None], g, psi + g - np.pi / 2)
        return ex - rd * np.sin(psi), ey + rd * np.cos(psi) - s

    bounds = [
        chord_lower_bound(along(phi), zero, s_tail, 1.0 / R, a, b)
        for phi in ((phi_max, -phi_max) if phi_max > 0 else (0.0,))
    ]
    psi_lo = np.maximum(0.0, np.pi / 2 - gam - phi_max)  # phi >= -phi_max
    psi_hi = np.minimum(gam, np.pi / 2 - gam + phi_max)  # phi <= phi_max
    has_fold = psi_lo < psi_hi
    f0 = np.where(has_fold, lane_distance(gam, np.where(has_fold, psi_hi, gam), rd), np.inf)
    f1 = np.where(psi_lo > 0, lane_distance(gam, np.maximum(psi_lo, 1e-300), rd), np.inf)
    f1 = np.where(has_fold, np.minimum(f1, s_tail), -1.0)  # s1 < s0: no fold
    fold_accel = 1.0 / R + np.sqrt(2.0) / rd
    bounds.append(chord_lower_bound(fold, np.where(has_fold, f0, 0.0), f1, fold_accel, a, b))
    inner = np.minimum.reduce([*bounds, np.full_like(R, np.inf)]) - r0
    return np.where(lane > 0, np.minimum(inner, lane / 2.0), -np.inf)
