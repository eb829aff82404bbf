"""Corner-turn geometry of Section IV: the follower's worst-case turning radius (18) and the
safe interval of the leader's turning radius R_L (19).

Frame and model (leader frame at the instant t* when L reaches the exit face of cell i):

* L at the origin, at the midpoint of the exit face x = 0, heading +x. Cell i is the free
  corridor x <= 0, |y| <= w/2; for a right turn cell i+1 is 0 <= x <= w_next, y <= w/2.
  Free space is what remains after inflating the walls by the robot radius r0.
* Inflation interpretation (decided here): the outer walls are straight, so inflating them is
  exact; the inner obstacle corner is inflated *round*. The true obstacle is the quadrant
  Q = {x <= -r0, y <= -w/2 - r0}; a robot centre is collision-free iff dist(p, Q) >= r0. The
  paper's critical point Z is the diagonal point of that rounded corner; the square-inflated
  corner of the cell map sits at (0, -w/2).
* Trailer model (the paper's): F at distance r_d behind L with its heading pointing at L,
  F = -r_d (cos phi, sin phi); y_F = -r_d sin phi, so phi > 0 is the inner side of a right
  turn. F turns on the circle of centre C = F + R_F (sin beta, -cos beta), R_F =
  sqrt(R_L^2 - r_d^2), and L (re-oriented tangent to CL, the paper's lambda_1) drives the
  circle of centre C and radius R_L until its heading is -y (the exit point E); then L runs
  straight down cell i+1 and F, still a trailer, follows the tractrix of that line
  (:mod:`viscert.models.tractrix`). Writing gamma = asin(r_d / R_L), C = R_L e(phi - gamma -
  pi/2): the whole formation is the phi = 0 one rotated by phi about L.

* Hand-over distance d (``handover``): L starts its arc at x = -d, not at the exit face --
  :mod:`viscert.models.leader_plan` hands over EXIT_CAPTURE before the physical face, which is r0
  before the face x = 0 of the inflated next cell. In L's frame at t* every wall then sits d
  further ahead: the corner Q = {x <= d - r0, y <= -w/2 - r0}, L's lane x_E >= d, the
  outer wall x <= d + w_next (the top wall y = w/2 is unchanged). d = 0 is the paper's model.
* The lower end of R_L (issue 14): the paper (and this module before) asked for the hand-off
  x_F(E) >= d, F out of cell i when L leaves its circle. Safety needs less: the exact
  clearance of F's whole swept path -- its arc, then its tractrix after E -- from the inflated
  corner (``corner``), with L's own arc and straight lane clear too (``lane``: x_E >= d).

A left turn is the mirror image y -> -y; the set |y_F| <= Y is symmetric, so its interval is the
same and only the sides named in the result change.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from viscert.models.errors import ParameterError
from viscert.models.tractrix import lane_margin, tractrix_clearance

FloatArray = NDArray[np.float64]

#: Cells of the first R_L grid and of each refinement of an end of the safe run.
GRID_CELLS = 400
#: Passes of the refinement of each end of the safe run, and the cells each one re-grids.
REFINE_LEVELS = 2
REFINE_WINDOW = 8
#: Bisection steps for the monotone bounds (interval shrinks by 2**-80: below float spacing).
BISECT_STEPS = 80
#: Absolute tolerance (times w) of the bisection on the follower offset bound.
OFFSET_TOL = 1e-6
#: Relative slack keeping the grid away from the singular point R_L = r_d (R_F = 0).
SINGULAR_SLACK = 1e-9


def _e(theta: FloatArray | float) -> tuple[FloatArray, FloatArray]:
    return np.cos(theta), np.sin(theta)


@dataclass(frozen=True)
class TurnGeometry:
    """One corner transition; validated when built (ParameterError names the field).

    ``follower_offset`` is Y, the largest |y_F| of the follower when L reaches the exit face;
    ``None`` means anywhere in the cell (Y = w/2). ``handover`` is d >= 0, how far before the
    exit face x = 0 L starts its arc (see the module docstring).
    """

    r0: float
    rd: float
    width: float
    next_width: float
    follower_offset: float | None = None
    left: bool = False
    handover: float = 0.0
    #: How far from L's line of travel (towards the turn) L may be at E, so that it is still
    #: before the hand-over line of cell i+1's own exit; inf: that exit is far away.
    next_exit: float = math.inf

    def __post_init__(self) -> None:
        for name in ("r0", "rd", "width", "next_width"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
                raise ParameterError(name, value, "a finite number > 0")
        if self.rd < 2 * self.r0:
            raise ParameterError(
                "rd", self.rd, f"rd >= 2*r0 = {2 * self.r0} (no inter-robot contact)"
            )
        d = self.handover
        if isinstance(d, bool) or not isinstance(d, int | float) or not math.isfinite(d) or d < 0:
            raise ParameterError("handover", d, "a finite distance >= 0 [m]")
        e = self.next_exit
        if isinstance(e, bool) or not isinstance(e, int | float) or math.isnan(e) or e <= 0:
            raise ParameterError("next_exit", e, "a distance > 0 [m] (inf: far away)")
        y = self.follower_offset
        if y is not None and (
            not isinstance(y, int | float) or not math.isfinite(y) or not 0 <= y <= self.width / 2
        ):
            raise ParameterError(
                "follower_offset", y, f"a number in [0, width/2 = {self.width / 2}]"
            )

    @property
    def offset(self) -> float:
        """Y: the bound on |y_F| actually used (w/2 when none is given)."""
        return self.width / 2 if self.follower_offset is None else float(self.follower_offset)

    @property
    def phi_max(self) -> float:
        """Largest bearing |phi| of F from straight behind L allowed by Y (F beside L at pi/2)."""
        return math.asin(min(self.offset, self.rd) / self.rd)


# ---------------------------------------------------------------- the paper's (18) and (19)
def paper_R_Fw(r0: float, rd: float, w: float) -> float | None:
    """The printed (18) (OCR read with the square roots over r_d^2 - w^2/4 only).

    Returns None where (18) is undefined: w > 2 r_d or a non-positive denominator.
    """
    if w > 2 * rd:
        return None
    s = math.sqrt(rd**2 - w**2 / 4)
    a = r0 * (math.sqrt(2) / 2 - 1)
    # (18): [(a + s)^2 + a^2] / [(w/rd) s + (w r0/rd)(sqrt2/2 - 1) - (2 r0/rd) s (sqrt2/2 - 1)]
    den = (
        w / rd * s + w * r0 / rd * (math.sqrt(2) / 2 - 1) - 2 * r0 / rd * s * (math.sqrt(2) / 2 - 1)
    )
    return None if den <= 0 else ((a + s) ** 2 + a**2) / den


def paper_R_L_bounds(
    r0: float, rd: float, w: float, wn: float
) -> tuple[float | None, float | None]:
    """The printed (19): sqrt(rd^2 + R_Fw^2) <= R_L <= wn + R_Fw w/(2 rd) + sqrt(rd^2 - w^2/4)."""
    r_fw = paper_R_Fw(r0, rd, w)
    if r_fw is None:
        return None, None
    return math.hypot(rd, r_fw), wn + r_fw * w / (2 * rd) + math.sqrt(rd**2 - w**2 / 4)


# ---------------------------------------------------------------- sympy derivation
def derive_R_F_crit() -> tuple[sp.Expr, tuple[sp.Symbol, ...]]:
    """Solve |C(phi) - Z| = R_F for R_F symbolically, F at bearing phi (paper's critical radius).

    The R_F^2 terms cancel (CF is perpendicular to FL), so the equation is linear in R_F.
    Returns (expression, (r0, rd, w, phi)); at sin(phi) = w/(2 rd) it is the derived (18).
    """
    r0, rd, w, R = sp.symbols("r_0 r_d w_i R_F", positive=True)
    phi = sp.Symbol("phi", real=True)
    c, s = sp.cos(phi), sp.sin(phi)
    xf, yf = -rd * c, -rd * s  # beta points at L: (cos beta, sin beta) = (c, s)
    xc, yc = xf + R * s, yf - R * c
    xz, yz = r0 * sp.sqrt(2) / 2 - r0, -w / 2 + r0 * sp.sqrt(2) / 2 - r0
    eq = sp.expand(sp.expand((xc - xz) ** 2 + (yc - yz) ** 2 - R**2).subs(s**2, 1 - c**2))
    poly = sp.Poly(eq, R)
    if poly.degree() != 1:
        raise ArithmeticError("|C - Z| = R_F is expected to be linear in R_F")
    c1, c0 = poly.all_coeffs()
    return -c0 / c1, (r0, rd, w, phi)


def paper_R_Fw_expr(r0: sp.Expr, rd: sp.Expr, w: sp.Expr, s: sp.Expr | None = None) -> sp.Expr:
    """The printed (18) as a sympy expression (same reading as :func:`paper_R_Fw`).

    ``s`` stands for sqrt(rd^2 - w^2/4) (default: that root).
    """
    s = sp.sqrt(rd**2 - w**2 / 4) if s is None else s
    a, k = r0 * (sp.sqrt(2) / 2 - 1), sp.sqrt(2) / 2 - 1
    return ((a + s) ** 2 + a**2) / (w / rd * s + w * r0 / rd * k - 2 * r0 / rd * s * k)


def derived_minus_printed_18() -> sp.Expr:
    """Remainder of numerator(derived - printed (18)) modulo rd^2 - s^2 - w^2/4: 0 iff equal.

    With s = sqrt(rd^2 - w^2/4) a symbol, F_w has sin(phi) = w/(2 rd), cos(phi) = s/rd, and the
    difference is rational; its numerator vanishes on rd^2 = s^2 + w^2/4 iff (18) is right.
    """
    expr, (r0, rd, w, phi) = derive_R_F_crit()
    s = sp.Symbol("s", positive=True)
    at_wall = expr.subs({sp.sin(phi): w / (2 * rd), sp.cos(phi): s / rd})
    num, _ = sp.fraction(sp.cancel(sp.together(at_wall - paper_R_Fw_expr(r0, rd, w, s))))
    return sp.rem(sp.Poly(num, rd), sp.Poly(rd**2 - s**2 - w**2 / 4, rd)).as_expr()


# ---------------------------------------------------------------- exact clearance
def arc_ray_distance(
    cx: FloatArray,
    cy: FloatArray,
    rho: FloatArray,
    th_a: FloatArray,
    th_b: FloatArray,
    a: float,
    b: float,
) -> FloatArray:
    """Exact min over the arc C + rho e(theta), theta in [th_a, th_b], of dist(p, ray).

    The ray is {x = a, y <= b}. dist to a convex set is C^1 off it, so its minimum on the
    arc is at an end, where its gradient is radial (on the line C-(a, b), or theta = 0, pi),
    or on the ray (the crossings of x = a). Broadcasts over arrays.
    """
    cx, cy, rho, th_a, th_b = np.broadcast_arrays(*map(np.asarray, (cx, cy, rho, th_a, th_b)))
    to_p = np.arctan2(b - cy, a - cx)
    cross = np.arccos(np.clip((a - cx) / rho, -1.0, 1.0))
    crosses = np.abs(a - cx) <= rho
    cands = [
        (th_a, True),
        (th_b, True),
        (to_p, True),
        (to_p + np.pi, True),
        (np.zeros_like(th_a), True),
        (np.full_like(th_a, np.pi), True),
        (cross, crosses),
        (-cross, crosses),
    ]
    best = np.full(cx.shape, np.inf)
    for i, (t, ok) in enumerate(cands):
        theta = t if i < 2 else th_a + np.mod(t - th_a, 2 * np.pi)
        ok = ok & (theta <= th_b) if i >= 2 else np.ones(cx.shape, bool)
        x, y = cx + rho * np.cos(theta), cy + rho * np.sin(theta)
        d = np.where(y <= b, np.abs(x - a), np.hypot(x - a, y - b))
        best = np.where(ok, np.minimum(best, d), best)
    return best


def _arc_clearance(geom: TurnGeometry, R: FloatArray) -> FloatArray:
    """Exact min over F's circular arcs (all |phi| <= phi_max) of dist(F, ray) - r0.

    The swept set of F's arcs is bounded by the arcs at phi = +-phi_max, the start and end
    curves and the fold where F passes closest to L's start, |F| = R_L - R_F; the distance to
    a convex set has no critical point off it, so its minimum lies on these five arcs.
    """
    rd, pm = geom.rd, geom.phi_max
    rf, gam = np.sqrt(R**2 - rd**2), np.arcsin(rd / R)
    a, b = geom.handover - geom.r0, -geom.width / 2 - geom.r0
    arcs: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]] = []
    for phi in (pm, -pm):  # F's own arcs, theta from gamma (at E) to pi/2 + phi (at t*)
        c, s = _e(phi - gam - np.pi / 2)
        arcs.append((R * c, R * s, rf, gam, np.maximum(gam, np.pi / 2 + phi)))
    zero = np.zeros_like(R)
    arcs.append((zero, zero, zero + rd, zero + np.pi - pm, zero + np.pi + pm))  # start: F at t*
    ce, se = _e(gam)
    arcs.append((rf * ce, rf * se, R, -np.pi / 2 - pm - gam, -np.pi / 2 + pm - gam))  # at E
    lo = np.maximum(-pm, 2 * gam - np.pi / 2)  # fold, where CF points at L's start
    arcs.append((zero, zero, R - rf, np.minimum(lo, pm) - gam - np.pi / 2, pm - gam - np.pi / 2))
    dist = [arc_ray_distance(*arc, a, b) for arc in arcs]
    fold = np.where(lo <= pm, dist[4], np.inf)
    return np.minimum.reduce([*dist[:4], fold]) - geom.r0


def follower_clearance(geom: TurnGeometry, R_L: FloatArray) -> FloatArray:
    """Lower bound of min over |phi| <= phi_max of dist(F, ray) - r0 along F's whole path:
    its arc (exact) and its tractrix after E (second-order bound, :mod:`viscert.models.tractrix`).

    The ray {x = d - r0, y <= -w/2 - r0} is the edge of Q facing cell i+1. With L's lane clear
    (x_E >= d, so F's tractrix tends to a line right of the ray) this test is exact for
    collisions with the inflated inner obstacle: F's path rises from y_F >= -w/2 (can't enter
    it) and then moves right and down monotonically (arc, then tractrix), so an entry into the
    inflated wall of cell i is followed by a crossing of x = d - r0 below y = -w/2, within r0
    of the ray. Unlike dist(F, Q), this is not 0 at a follower that starts on the wall of cell
    i, so a grid in R_L can certify it. F need not have left cell i when L reaches E.
    """
    R = np.asarray(R_L, dtype=float)
    a, b = geom.handover - geom.r0, -geom.width / 2 - geom.r0
    arcs = _arc_clearance(geom, R)
    # every tractrix point has x >= x_F(E), so its margin is >= the hand-off margin: where
    # that already exceeds the arcs' clearance the tractrix cannot be the minimum
    gam = np.arcsin(geom.rd / R)
    handoff = lane_margin(R, gam, geom.phi_max, geom.handover) - geom.rd * np.sin(gam)
    need = (handoff < arcs) | (handoff < 0)
    after = np.full_like(R, np.inf)
    after[need] = tractrix_clearance(R[need], geom.rd, geom.phi_max, a, b, geom.r0, geom.handover)
    return np.minimum(arcs, after)


def leader_clearance(geom: TurnGeometry, R_L: FloatArray) -> FloatArray:
    """Exact min over |phi| <= phi_max of dist(L, ray) - r0 along L's arc (the same argument
    as :func:`follower_clearance`; L's lane is :func:`viscert.models.tractrix.lane_margin`).

    L's arcs all start at L (the origin), so their swept set is bounded by the arcs at
    phi = +-phi_max and the curve of exit points E(phi), a circle of radius R_L about (R_L, 0).
    """
    R = np.asarray(R_L, dtype=float)
    pm, gam = geom.phi_max, np.arcsin(geom.rd / R)
    a, b = geom.handover - geom.r0, -geom.width / 2 - geom.r0
    zero = np.zeros_like(R)
    dist = []
    for phi in (pm, -pm):  # L's arcs, theta from 0 (at E) to phi - gamma + pi/2 (at t*)
        c, s = _e(phi - gam - np.pi / 2)
        dist.append(
            arc_ray_distance(R * c, R * s, R, zero, np.maximum(zero, phi - gam + np.pi / 2), a, b)
        )
    dist.append(arc_ray_distance(R, zero, R, -pm - gam - np.pi / 2, pm - gam - np.pi / 2, a, b))
    return np.minimum.reduce(dist) - geom.r0


def motion_bound(geom: TurnGeometry, R_L: FloatArray) -> FloatArray:
    """Bound of |d(point)/dR_L| over both robots' paths at fixed path parameters, at R_L.

    Each path point is parametrised by (phi, a fraction of its arc, or s on the tractrix), a
    set that does not depend on R_L; |dC/dR| = R/R_F and |dgamma/dR| = r_d / (R R_F). F's
    arc C + R_F e(theta), theta between gamma and a fixed end: R/R_F + R/R_F + r_d/R. L's arc
    C + R_L e(theta), theta in [0, phi - gamma + pi/2]: R/R_F + 1 + r_d/R_F. The tractrix
    E + T(gamma, s), E = C + (R_L, 0), |dpsi/dgamma| <= 1: R/R_F + 1 + r_d^2/(R R_F), below
    L's. Every term decreases in R_L: the value at a cell's left end bounds the whole cell,
    and the minimum over the paths moves no faster than this.
    """
    R = np.asarray(R_L, dtype=float)
    rd = geom.rd
    rf = np.sqrt(R**2 - rd**2)
    return np.maximum(2 * R / rf + rd / R, (R + rd) / rf + 1.0)


def path_clearance(geom: TurnGeometry, R_L: FloatArray) -> FloatArray:
    """min(follower_clearance, leader_clearance): both robots clear of the inflated corner."""
    return np.minimum(follower_clearance(geom, R_L), leader_clearance(geom, R_L))


@dataclass(frozen=True)
class TurnMargins:
    """Worst case over |phi| <= phi_max of each constraint at one R_L; each is safe iff >= 0."""

    corner: float  # dist(robot, ray) - r0 over both whole paths (path_clearance)
    handoff: float  # x_F at E - d: F has left cell i when L leaves its circle (not required)
    outer_wall: float  # d + next_width - max x of L (phi = +max); F's arc lies inside L's
    top_wall: float  # w/2 - max y of L (phi = +max); F's arc lies inside L's
    next_exit: float = math.inf  # next_exit - max |y| of E: L meets its next field in time
    lane: float = math.inf  # min x_E - d: L's straight run down cell i+1 clears the corner

    @property
    def worst(self) -> float:
        """The smallest margin of the constraints (the hand-off is informative only)."""
        return min(self.corner, self.lane, self.outer_wall, self.top_wall, self.next_exit)


def _wall_margins(geom: TurnGeometry, R: float) -> tuple[float, float, float, float]:
    """Closed-form (lane, outer_wall, top_wall, next_exit) margins at R_L, worst over phi."""
    rd, pm = geom.rd, geom.phi_max
    gam = math.asin(rd / R)
    lane = float(lane_margin(np.array(R), np.array(gam), pm, geom.handover))
    # L passes over the top of its circle iff phi >= gamma; otherwise it never rises
    top = R * (1 - math.cos(pm - gam)) if pm >= gam else 0.0
    # E = C + (R_L, 0), C = R_L e(phi - gamma - pi/2): |y_E| = R_L cos(phi - gamma)
    reach = R if gam <= pm else R * math.cos(gam - pm)
    outer = geom.handover + geom.next_width - R * (1 + math.sin(pm - gam))
    return lane, outer, geom.width / 2 - top, geom.next_exit - reach


def handoff_margin(geom: TurnGeometry, R: float) -> float:
    """min over phi of x_F(E) - d = x_E - r_d sin(gamma) - d (the paper's old lower end)."""
    gam = math.asin(geom.rd / R)
    return float(lane_margin(np.array(R), np.array(gam), geom.phi_max, geom.handover)) - (
        geom.rd * math.sin(gam)
    )


def turn_margins(geom: TurnGeometry, R_L: float) -> TurnMargins:
    """Worst-case margins of the turn at R_L (each monotone in R_L except the corner)."""
    if not (math.isfinite(R_L) and geom.rd < R_L):
        raise ParameterError("R_L", R_L, f"a finite number > rd = {geom.rd}")
    lane, outer, top, ahead = _wall_margins(geom, float(R_L))
    corner = float(path_clearance(geom, np.array([float(R_L)]))[0])
    return TurnMargins(
        corner=corner,
        handoff=handoff_margin(geom, float(R_L)),
        outer_wall=outer,
        top_wall=top,
        next_exit=ahead,
        lane=lane,
    )


# ---------------------------------------------------------------- the sound interval
@dataclass(frozen=True)
class TurnInterval:
    """Safe R_L interval for one transition, beside the paper's (18)/(19) values.

    Every R_L in [R_L_min, R_L_max] keeps both robots clear for every follower position with
    |y_F| <= offset (exact float64 margins at grid points, a bound on the motion of the
    swept set in between; not outward-rounded).
    """

    geometry: TurnGeometry
    feasible: bool
    R_L_min: float | None
    R_L_max: float | None
    R_Fw: float | None  # sqrt(R_L_min^2 - rd^2): the sound worst-case follower radius
    R_Fw_paper: float | None
    R_L_min_paper: float | None
    R_L_max_paper: float | None
    min_bound_by: str  # the constraint that sets R_L_min ("lane" or "corner")
    max_bound_by: str  # "outer_wall", "top_wall", "next_exit" or "corner"
    feasible_offset: float | None  # when infeasible: largest Y that is feasible, None if none
    resolution: float  # width of the last grid cell used at each end


def _bisect(f: Callable[[float], bool], lo: float, hi: float) -> float:
    """Smallest x in [lo, hi] (to float spacing) with f(x) True, f monotone False -> True."""
    return _bracket(f, lo, hi)[1]


def _last_false(f: Callable[[float], bool], lo: float, hi: float) -> float:
    """Largest x in [lo, hi] (to float spacing) with f(x) False, f monotone False -> True.

    The upper ends of R_L come from here: the first R at which a wall margin is negative is
    not safe, the last one before it is (the bisection's ``hi`` would be one step outside).
    """
    return _bracket(f, lo, hi)[0]


def _bracket(f: Callable[[float], bool], lo: float, hi: float) -> tuple[float, float]:
    """(lo, hi) after bisection: f(lo) False and f(hi) True when f(hi) was True at the start."""
    for _ in range(BISECT_STEPS):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if f(mid) else (mid, hi)
    return lo, hi


def _monotone_bounds(geom: TurnGeometry) -> tuple[float, float, str]:
    """Exact [lo, hi] from L's lane (increasing in R_L) and the walls (decreasing)."""
    rd, pm = geom.rd, geom.phi_max
    # lane: x_E - d = R_L (1 + sin(-phi_max - gamma)) - d, gamma = asin(rd / R_L) falling: the
    # margin increases in R_L; it is -d while phi_max + gamma >= pi/2, i.e. R_L <= rd / cos.
    if pm >= np.pi / 2:
        return math.inf, -math.inf, "top_wall"
    lo = rd / math.cos(pm)
    top = 2 * lo
    while _wall_margins(geom, top)[0] <= 0:  # -> inf: 1 - sin(phi_max) > 0
        top *= 2
    lo = max(_bisect(lambda R: _wall_margins(geom, R)[0] > 0, lo, top), rd * (1 + SINGULAR_SLACK))
    big = geom.handover + geom.next_width + rd  # R_L (1 - sin gamma) <= outer reach
    least = rd * (1 + SINGULAR_SLACK)
    hi_outer = _last_false(lambda R: _wall_margins(geom, R)[1] < 0, least, big)
    hi_top = math.inf
    if pm > 0 and _wall_margins(geom, big)[2] < 0:
        hi_top = _last_false(lambda R: _wall_margins(geom, R)[2] < 0, least, big)
    hi_exit = math.inf  # |y_E| grows with R_L: R cos(gamma - pm), gamma = asin(rd / R) falling
    if _wall_margins(geom, big)[3] < 0:
        hi_exit = _last_false(lambda R: _wall_margins(geom, R)[3] < 0, least, big)
    bounds = {"outer_wall": hi_outer, "top_wall": hi_top, "next_exit": hi_exit}
    by = min(bounds, key=lambda k: bounds[k])
    return lo, bounds[by], by


def _certified_cells(geom: TurnGeometry, grid: FloatArray) -> NDArray[np.bool_]:
    """Cell j certified iff c_j + c_{j+1} >= D_j: clearance >= 0 on all of [R_j, R_{j+1}].

    c is :func:`path_clearance` (a lower bound at each grid point), D_j = motion_bound(R_j) h:
    the clearance is D_j / h-Lipschitz in R_L over the cell, so inside it it is
    >= (c_j + c_{j+1} - D_j) / 2.
    """
    c = path_clearance(geom, grid)
    moved = motion_bound(geom, grid[:-1]) * np.diff(grid)
    return c[:-1] + c[1:] >= moved


def _refine(geom: TurnGeometry, edge: float, limit: float, h: float) -> tuple[float, float]:
    """Move a run's end ``edge`` towards ``limit`` over certified cells, finer each pass.

    Each of REFINE_LEVELS passes grids the REFINE_WINDOW cells (width h) beyond the edge into
    GRID_CELLS cells and keeps the certified ones that touch the run; returns (edge, width).
    """
    sign = 1.0 if limit > edge else -1.0
    for _ in range(REFINE_LEVELS):
        far = edge + sign * min(REFINE_WINDOW * h, abs(limit - edge))
        if far == edge:
            break
        sub = np.linspace(min(edge, far), max(edge, far), GRID_CELLS + 1)
        bad = np.flatnonzero(~_certified_cells(geom, sub))
        if sign < 0:
            edge = float(sub[bad[-1] + 1] if bad.size else sub[0])
        else:
            edge = float(sub[bad[0]] if bad.size else sub[-1])
        h = float(sub[1] - sub[0])
    return float(edge), float(h)


def _safe_run(geom: TurnGeometry, lo: float, hi: float) -> tuple[float, float, float] | None:
    """First run of certified cells in [lo, hi], both ends refined; None if no cell."""
    grid = np.linspace(lo, hi, GRID_CELLS + 1)
    ok = _certified_cells(geom, grid)
    if not ok.any():
        return None
    j0 = int(np.argmax(ok))
    j1 = j0 + int(np.argmin(np.append(ok[j0:], False)))  # one past the run's last cell
    r_min, r_max, res = float(grid[j0]), float(grid[j1]), float(grid[1] - grid[0])
    if j0 > 0:
        r_min, res = _refine(geom, r_min, lo, res)
    if j1 < GRID_CELLS:
        r_max, res = _refine(geom, r_max, hi, float(grid[1] - grid[0]))
    return r_min, r_max, res


def _feasible(geom: TurnGeometry) -> bool:
    """Whether some cell of the first R_L grid is certified (what :func:`_interval` decides)."""
    lo, hi, _ = _monotone_bounds(geom)
    return lo < hi and bool(_certified_cells(geom, np.linspace(lo, hi, GRID_CELLS + 1)).any())


def _interval(geom: TurnGeometry) -> tuple[float, float, str, str, float] | None:
    lo, hi, max_by = _monotone_bounds(geom)
    if not lo < hi:
        return None
    run = _safe_run(geom, lo, hi)
    if run is None:
        return None
    r_min, r_max, res = run
    at_min = turn_margins(geom, r_min)
    min_by = "lane" if at_min.lane <= at_min.corner else "corner"
    return r_min, r_max, min_by, (max_by if r_max == hi else "corner"), res


def turn_interval(geom: TurnGeometry) -> TurnInterval:
    """The sound safe interval of R_L for the transition, with the paper's values beside it.

    When no R_L is safe, ``feasible_offset`` is the largest follower offset bound Y (bisection)
    for which one is, or None when even Y = 0 (F straight behind L) is infeasible.
    """
    r_fw_paper = paper_R_Fw(geom.r0, geom.rd, geom.width)
    lo_p, hi_p = paper_R_L_bounds(geom.r0, geom.rd, geom.width, geom.next_width)
    found = _interval(geom)
    feasible_offset: float | None = None
    if found is None:

        def at(y: float) -> TurnGeometry:
            return dataclasses.replace(geom, follower_offset=y)

        if _feasible(at(0.0)):
            y_lo, y_hi = 0.0, geom.offset
            while y_hi - y_lo > OFFSET_TOL * geom.width:
                mid = 0.5 * (y_lo + y_hi)
                y_lo, y_hi = (mid, y_hi) if _feasible(at(mid)) else (y_lo, mid)
            feasible_offset = y_lo
        return TurnInterval(
            geom, False, None, None, None, r_fw_paper, lo_p, hi_p, "", "", feasible_offset, 0.0
        )
    r_min, r_max, min_by, max_by, res = found
    return TurnInterval(
        geom,
        True,
        r_min,
        r_max,
        math.sqrt(r_min**2 - geom.rd**2),
        r_fw_paper,
        lo_p,
        hi_p,
        min_by,
        max_by,
        None,
        res,
    )
