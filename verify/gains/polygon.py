"""Convex polygons in the (k1, k2) gain plane: clipping by half-planes, hulls, edges."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Points closer than this (relative to the box) are the same vertex.
VERTEX_RTOL = 1e-12


def box_polygon(lo: tuple[float, float], hi: tuple[float, float]) -> FloatArray:
    """The box [lo, hi] as a counter-clockwise polygon."""
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]], dtype=float)


def clip(polygon: FloatArray, a: FloatArray, b: float) -> FloatArray:
    """Sutherland-Hodgman: the part of a convex polygon where a . k <= b."""
    if len(polygon) == 0:
        return polygon
    values = polygon @ a - b
    out: list[FloatArray] = []
    n = len(polygon)
    for i in range(n):
        p, q = polygon[i], polygon[(i + 1) % n]
        vp, vq = values[i], values[(i + 1) % n]
        if vp <= 0.0:
            out.append(p)
        if (vp < 0.0 < vq) or (vq < 0.0 < vp):
            t = vp / (vp - vq)
            out.append(p + t * (q - p))
    return np.array(out, dtype=float).reshape(-1, 2)


def intersect(polygon: FloatArray, halfplanes: FloatArray) -> FloatArray:
    """Clip ``polygon`` by every row (a1, a2, b) of ``halfplanes`` (a1 k1 + a2 k2 <= b)."""
    for a1, a2, b in halfplanes:
        polygon = clip(polygon, np.array([a1, a2]), b)
        if len(polygon) == 0:
            break
    return polygon


def convex_hull(points: FloatArray) -> FloatArray:
    """Counter-clockwise convex hull (Andrew's monotone chain), collinear points dropped."""
    pts = np.unique(np.asarray(points, dtype=float).reshape(-1, 2), axis=0)
    if len(pts) <= 2:
        return pts
    scale = float(np.max(np.abs(pts))) or 1.0
    tol = VERTEX_RTOL * 1e3 * scale * scale  # area-like: drop near-collinear and near-equal

    def cross(o: FloatArray, a: FloatArray, b: FloatArray) -> float:
        value = float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))
        return 0.0 if abs(value) <= tol else value

    lower: list[FloatArray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[FloatArray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def edges_as_halfplanes(vertices: FloatArray) -> FloatArray:
    """Rows (a1, a2, b) with a1 k1 + a2 k2 <= b describing a CCW convex polygon."""
    rows = []
    n = len(vertices)
    for i in range(n):
        p, q = vertices[i], vertices[(i + 1) % n]
        normal = np.array([q[1] - p[1], p[0] - q[0]])  # outward for CCW order
        length = float(np.hypot(*normal))
        if length == 0.0:
            continue
        normal /= length
        rows.append([normal[0], normal[1], float(normal @ p)])
    return np.array(rows, dtype=float).reshape(-1, 3)


def contains(vertices: FloatArray, point: FloatArray, atol: float = 0.0) -> bool:
    """True when ``point`` lies in the CCW convex polygon (within ``atol``)."""
    rows = edges_as_halfplanes(vertices)
    return bool(np.all(rows[:, :2] @ point <= rows[:, 2] + atol))


def nonredundant(rows: FloatArray, interior: FloatArray) -> FloatArray:
    """The rows (a1, a2, b) that shape {k : a . k <= b}, given a strictly interior point.

    Duality: with beta = b - a . k0 > 0, the constraint a . k <= b is redundant exactly when
    a / beta lies inside the convex hull of the other dual points a / beta and the origin.
    Rows with beta <= 0 are kept (they cut through ``interior``).
    """
    from scipy.spatial import ConvexHull, QhullError

    beta = rows[:, 2] - rows[:, :2] @ interior
    cutting = beta <= 0.0
    dual = rows[~cutting, :2] / beta[~cutting, None]
    kept = rows[~cutting]
    if len(dual) >= 3:
        try:
            hull = ConvexHull(np.vstack([dual, np.zeros((1, 2))]))
            idx = hull.vertices[hull.vertices < len(dual)]
            kept = kept[np.sort(idx)]
        except QhullError:  # degenerate (collinear) dual points: keep them all
            pass
    return np.vstack([rows[cutting], kept])


def tightest_per_direction(rows: FloatArray) -> FloatArray:
    """Keep, per direction bin of the normal, the tightest cut: a relaxation (a superset)."""
    if len(rows) == 0:
        return rows
    angles = np.round(np.arctan2(rows[:, 1], rows[:, 0]) * 2000.0).astype(np.int64)
    order = np.lexsort((rows[:, 2], angles))
    first = np.ones(len(order), dtype=bool)
    first[1:] = angles[order][1:] != angles[order][:-1]
    return rows[order][first]
