"""A convex camera footprint in place of the paper's K, and the faces of its boundary.

The footprint is a convex polygon in F's camera frame (x forward, y left, metres, vertices
counter-clockwise). L's position in that frame is p = rho (cos phi, sin phi), so edge i from
vertex a to vertex b, with outward normal n = (b_y - a_y, a_x - b_x) and c = n . a, is the
affine constraint n . p - c <= 0. It is written in the normalised form that generalises the
paper's (9), so that the paper's triangle reproduces h1 and h2 term for term:

* c != 0 (the edge's line misses F): rho (n . u(phi)) <= c with u = (cos phi, sin phi), i.e.
  h = sgn(c) (rho - c / (n . u(phi))) <= 0 -- a range in metres like h2 (the paper's front
  chord has c > 0; a minimum range, c < 0, flips the sign). Face: rho = c / (n . u(phi)),
  phi between the bearings of a and b.
* c = 0 (an edge through F, the footprint's apex): h = +-(phi - phi_e) <= 0, a bearing in
  radians like h1. Face: phi = phi_e, rho between 2 r_0 (or 0) and the far vertex's range.

Multiplying h by a positive function does not change Nagumo's condition on its face (h = 0
there), only the unit of the margin; this choice keeps margins comparable with the paper's.
Every vertex is held as an exact rational (the float the user gave), so the faces are exactly
the polygon's, whatever the rounding of the numeric forms generated from them. This module is
the polygon and its validation (no sympy: the parameters import it);
:mod:`viscert.models.footprint_faces` builds the faces.

The collision constraint h3 = 2 r_0 - rho <= 0 is supported where it cuts the footprint in one
arc: either the circle rho = 2 r_0 misses the footprint (a footprint with a minimum range
above 2 r_0: h3 is inactive and has no face) or F is a vertex and the circle crosses only the
two edges through F (the paper's case). Anything else is refused (see
:func:`collision_mode`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import cast

from viscert.models.errors import ParameterError

#: The most vertices a footprint may have (a resource limit: two corner faces a vertex).
MAX_VERTICES = 64
#: The largest |coordinate| of a vertex [m] (the scenario's length limit).
MAX_COORDINATE_M = 1e6


@dataclass(frozen=True)
class Footprint:
    """A validated convex polygon, vertices counter-clockwise in F's camera frame [m].

    Refused (ParameterError "footprint"): fewer than 3 vertices, a non-finite or non-number
    coordinate, duplicate vertices, collinear consecutive vertices (a degenerate corner),
    clockwise order, a non-convex or self-intersecting polygon, and a polygon reaching
    behind the camera (a vertex with x <= 0 other than F itself: the laws need |phi| < pi/2).
    """

    vertices: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", _checked_vertices(self.vertices))

    @property
    def exact(self) -> tuple[tuple[Fraction, Fraction], ...]:
        """The vertices as exact rationals (the floats themselves)."""
        return tuple((Fraction(x), Fraction(y)) for x, y in self.vertices)

    @property
    def apex(self) -> int | None:
        """The index of the vertex at F (the origin), or None."""
        for i, (x, y) in enumerate(self.vertices):
            if x == 0.0 and y == 0.0:
                return i
        return None

    def edges(self) -> tuple[tuple[tuple[Fraction, Fraction], Fraction], ...]:
        """(n, c) of every edge i (vertex i to i + 1): the polygon is n . p <= c for all."""
        v = self.exact
        out = []
        for i, (ax, ay) in enumerate(v):
            bx, by = v[(i + 1) % len(v)]
            n = (by - ay, ax - bx)
            out.append((n, n[0] * ax + n[1] * ay))
        return tuple(out)

    def contains_strictly(self, x: float, y: float) -> bool:
        """True iff (x, y) lies in the interior (exact rational arithmetic)."""
        px, py = Fraction(x), Fraction(y)
        return all(n[0] * px + n[1] * py < c for n, c in self.edges())

    def min_range_squared(self) -> Fraction:
        """The squared distance from F to the polygon (0 if F is in it), exact."""
        if all(n[0] * 0 + n[1] * 0 <= c for n, c in self.edges()):
            return Fraction(0)
        v = self.exact
        best: Fraction | None = None
        for i, a in enumerate(v):
            b = v[(i + 1) % len(v)]
            d = (b[0] - a[0], b[1] - a[1])
            t = -(a[0] * d[0] + a[1] * d[1]) / (d[0] ** 2 + d[1] ** 2)
            t = min(max(t, Fraction(0)), Fraction(1))
            q = (a[0] + t * d[0], a[1] + t * d[1])
            dist = q[0] ** 2 + q[1] ** 2
            best = dist if best is None or dist < best else best
        return cast(Fraction, best)

    def to_json(self) -> list[list[float]]:
        return [[x, y] for x, y in self.vertices]


def _checked_vertices(raw: object) -> tuple[tuple[float, float], ...]:
    """The vertices as float pairs, or ParameterError "footprint" saying what is wrong."""
    if isinstance(raw, str | bytes) or not isinstance(raw, Sequence):
        raise ParameterError("footprint", raw, "a list of [x, y] vertices")
    if not 3 <= len(raw) <= MAX_VERTICES:
        raise ParameterError(
            "footprint", f"{len(raw)} vertices", f"between 3 and {MAX_VERTICES} vertices"
        )
    out: list[tuple[float, float]] = []
    for i, vertex in enumerate(raw):
        if isinstance(vertex, str | bytes) or not isinstance(vertex, Sequence) or len(vertex) != 2:
            raise ParameterError(f"footprint vertex {i}", vertex, "a pair [x, y] of numbers")
        pair = []
        for value in vertex:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParameterError(f"footprint vertex {i}", vertex, "a pair [x, y] of numbers")
            number = float(value)
            if not math.isfinite(number) or abs(number) > MAX_COORDINATE_M:
                raise ParameterError(
                    f"footprint vertex {i}",
                    vertex,
                    f"finite coordinates of at most {MAX_COORDINATE_M:g} m",
                )
            pair.append(number + 0.0)  # -0.0 -> 0.0
        out.append((pair[0], pair[1]))
    if len(set(out)) != len(out):
        raise ParameterError("footprint", out, "distinct vertices (a vertex is repeated)")
    exact = [(Fraction(x), Fraction(y)) for x, y in out]
    crosses = [_cross(exact, i) for i in range(len(exact))]
    for i, cross in enumerate(crosses):
        if cross == 0:
            raise ParameterError(
                "footprint",
                out,
                f"no three consecutive collinear vertices (vertex {(i + 1) % len(exact)} lies "
                "on the line of its neighbours: a degenerate polygon)",
            )
    if all(c < 0 for c in crosses):
        raise ParameterError("footprint", out, "vertices counter-clockwise (got clockwise)")
    if any(c < 0 for c in crosses):
        i = next(k for k, c in enumerate(crosses) if c < 0)
        raise ParameterError(
            "footprint",
            out,
            f"a convex polygon (the turn at vertex {(i + 1) % len(exact)} is clockwise: "
            "non-convex or self-intersecting)",
        )
    turning = 0.0
    for i, a in enumerate(exact):
        b, c = exact[(i + 1) % len(exact)], exact[(i + 2) % len(exact)]
        dot = (b[0] - a[0]) * (c[0] - b[0]) + (b[1] - a[1]) * (c[1] - b[1])
        turning += math.atan2(float(crosses[i]), float(dot))
    if round(turning / (2.0 * math.pi)) != 1:  # every turn left, yet winding twice: a star
        raise ParameterError(
            "footprint", out, "a simple polygon (it winds around more than once: self-intersecting)"
        )
    for i, (x, y) in enumerate(out):
        if x <= 0.0 and (x, y) != (0.0, 0.0):
            raise ParameterError(
                f"footprint vertex {i}",
                [x, y],
                "x > 0 (or F itself, [0, 0]): the footprint must lie in front of the camera, "
                "where the laws are defined (|phi| < 90 deg)",
            )
    return tuple(out)


def _cross(v: Sequence[tuple[Fraction, Fraction]], i: int) -> Fraction:
    a, b, c = v[i], v[(i + 1) % len(v)], v[(i + 2) % len(v)]
    return (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])


def paper_triangle(alpha: float, L_s: float) -> Footprint:
    """The paper's K as a footprint: apex at F, half angle alpha, chord r cos phi = L_s cos
    alpha (the vertices rounded to float; the faces are then exactly this triangle's)."""
    d = L_s * math.cos(alpha)
    half = d * math.tan(alpha)
    return Footprint(((0.0, 0.0), (d, -half), (d, half)))


def collision_mode(footprint: Footprint, r_0: float, include_collision: bool) -> str:
    """How h3 = 2 r_0 - rho <= 0 meets the footprint: "off", "inactive" or "apex".

    "inactive": the closed disc rho <= 2 r_0 misses the footprint (no h3 face). "apex": F is
    a vertex and the circle crosses only the two edges through F (2 r_0 below the distance
    from F to the line of every other edge; one arc, as in the paper). Otherwise
    ParameterError "footprint" with the reason (exact rational comparisons).
    """
    if not include_collision:
        return "off"
    two_r0 = 2 * Fraction(r_0)
    apex = footprint.apex
    if apex is None:
        if two_r0**2 < footprint.min_range_squared():
            return "inactive"
        raise ParameterError(
            "footprint",
            footprint.to_json(),
            f"a footprint the collision circle rho = 2 r_0 = {float(two_r0):g} m misses (its "
            f"minimum range is {math.sqrt(footprint.min_range_squared()):.6g} m) or one with F "
            "as a vertex; or turn the collision face off (--no-collision)",
        )
    n_vertices = len(footprint.vertices)
    for i, (n, c) in enumerate(footprint.edges()):
        if i in (apex, (apex - 1) % n_vertices):
            continue
        if not two_r0**2 * (n[0] ** 2 + n[1] ** 2) < c**2:
            raise ParameterError(
                "footprint",
                footprint.to_json(),
                f"edge {i}'s line outside the collision circle rho = 2 r_0 = "
                f"{float(two_r0):g} m (it comes nearer to F: the circle must cross only the "
                "two edges through F)",
            )
    return "apex"


#: The keys of a footprint file (``--footprint FILE.toml``).
FILE_KEYS = ("vertices", "name")


def footprint_from_table(table: Mapping[str, object], where: str = "footprint") -> Footprint:
    """The footprint of a parsed TOML table ``vertices = [[x, y], ...]`` (metres, F's camera
    frame, counter-clockwise) with an optional ``name``; ParameterError naming ``where``."""
    unknown = sorted(set(table) - set(FILE_KEYS))
    if unknown:
        raise ParameterError(f"{where}.{unknown[0]}", table[unknown[0]], "vertices or name")
    if "vertices" not in table:
        raise ParameterError(f"{where}.vertices", None, "a list of [x, y] vertices [m]")
    name = table.get("name", "")
    if not isinstance(name, str):
        raise ParameterError(f"{where}.name", name, "a string")
    return Footprint(cast(tuple[tuple[float, float], ...], table["vertices"]))  # checked there
