"""Corner-turn geometry (18)-(19): oracles are an independent construction of C and Z, dense
brute-force evaluation, and RK4 simulations of the leader on its circle pulling a trailer."""

from __future__ import annotations

import json
import math
from typing import TypedDict

import numpy as np
import pytest
import sympy as sp
import viscert.cli.main as cli
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from viscert.models.errors import ParameterError
from viscert.models.turning import (
    TurnGeometry,
    arc_ray_distance,
    derive_R_F_crit,
    derived_minus_printed_18,
    follower_clearance,
    paper_R_Fw,
    paper_R_L_bounds,
    turn_interval,
    turn_margins,
)

CONSTRUCTION_RTOL = 1e-9
SIM_ATOL = 1e-6  # RK4 with 2000 steps per phase: the trailer stays on its circle to ~1e-10
HIT = -1e-2  # "hits the wall": penetration deeper than this
HIT_STEPS = 500  # a hit of 1e-2 needs no fine steps
BRUTE_ATOL = 1e-3
SETTINGS = settings(max_examples=25, deadline=None, derandomize=True)

# (r0, rd, w, wn, Y): feasible cases, bound by the hand-off or by the corner
Case = tuple[float, float, float, float, float]
FEASIBLE: list[Case] = [
    (0.2, 1.0, 1.0, 2.0, 0.25),
    (0.2, 1.5, 1.0, 1.5, 0.0),
    (0.1, 1.0, 1.2, 1.5, 0.25),
]


def geometries() -> st.SearchStrategy[tuple[float, float, float]]:
    """(r0, rd, w) with 2 r0 <= rd and w <= 2 rd, so that (18) is defined."""
    return st.tuples(st.floats(0.05, 0.3), st.floats(1.0, 3.0), st.floats(0.3, 1.0)).map(
        lambda t: (t[0], max(t[1], 2 * t[0]), t[2] * 2 * max(t[1], 2 * t[0]) * 0.95)
    )


# ------------------------------------------------------------------ (18)
@SETTINGS
@given(geometries())
def test_paper_R_Fw_puts_Z_on_the_follower_circle(g: tuple[float, float, float]) -> None:
    """Independent construction: F_w on the wall, beta at L, C from R_Fw, then |C - Z| = R_Fw."""
    r0, rd, w = g
    R = paper_R_Fw(r0, rd, w)
    if R is None:
        return
    xf, yf = -math.sqrt(rd**2 - w**2 / 4), -w / 2
    beta = math.atan2(-yf, -xf)
    c = np.array([xf + R * math.sin(beta), yf - R * math.cos(beta)])
    z = np.array([r0 * math.sqrt(2) / 2 - r0, -w / 2 + r0 * math.sqrt(2) / 2 - r0])
    np.testing.assert_allclose(np.linalg.norm(c - z), R, rtol=CONSTRUCTION_RTOL)
    # Z is the diagonal point of the round inflation of the true corner (-r0, -w/2 - r0)
    np.testing.assert_allclose(np.linalg.norm(z - [-r0, -w / 2 - r0]), r0, rtol=1e-12)


def test_sympy_derivation_equals_printed_18() -> None:
    assert derived_minus_printed_18() == 0
    expr, (r0, rd, w, phi) = derive_R_F_crit()
    f = sp.lambdify((r0, rd, w), expr.subs(phi, sp.asin(w / (2 * rd))), "math")
    for args in [(0.2, 1.0, 1.0), (0.1, 2.0, 1.5), (0.3, 1.2, 2.0)]:
        expected = paper_R_Fw(*args)
        assert expected is not None
        np.testing.assert_allclose(f(*args), expected, rtol=1e-12)


# ------------------------------------------------------------------ exact clearance
@SETTINGS
@given(st.floats(-2, 2), st.floats(-2, 2), st.floats(0.1, 2), st.floats(-4, 4), st.floats(0, 6))
def test_arc_ray_distance_matches_dense_sampling(
    cx: float, cy: float, rho: float, ta: float, span: float
) -> None:
    a, b = -0.2, -0.7
    th = np.linspace(ta, ta + span, 20001)
    x, y = cx + rho * np.cos(th), cy + rho * np.sin(th)
    brute = np.where(y <= b, np.abs(x - a), np.hypot(x - a, y - b)).min()
    exact = arc_ray_distance(
        np.array([cx]), np.array([cy]), np.array([rho]), np.array([ta]), np.array([ta + span]), a, b
    )[0]
    assert exact <= brute + 1e-12
    assert brute - exact <= rho * span / 20000 + 1e-9


def _trailer_after_exit(
    lx: NDArray[np.float64],
    ly: NDArray[np.float64],
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    length: float,
    steps: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """RK4 of the trailer F (link |L - F| kept) while L runs ``length`` straight down -y.

    Independent of the closed-form tractrix: F' = (v_L . e) e with e = (L - F)/|L - F|.
    Returns F's positions, one column per step.
    """
    h = length / steps

    def rhs(
        fx: NDArray[np.float64], fy: NDArray[np.float64], t: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        ex, ey = lx - fx, ly - t - fy
        n = np.hypot(ex, ey)
        ex, ey = ex / n, ey / n
        return -ey * ex, -ey * ey  # v_L = (0, -1)

    xs, ys = [x], [y]
    for k in range(steps):
        t = k * h
        k1 = rhs(x, y, t)
        k2 = rhs(x + h / 2 * k1[0], y + h / 2 * k1[1], t + h / 2)
        k3 = rhs(x + h / 2 * k2[0], y + h / 2 * k2[1], t + h / 2)
        k4 = rhs(x + h * k3[0], y + h * k3[1], t + h)
        x = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        y = y + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        xs.append(x)
        ys.append(y)
    return np.stack(xs, axis=-1), np.stack(ys, axis=-1)


def _swept_brute(geom: TurnGeometry, R: float, n: int = 401) -> float:
    """dist(F, ray) - r0 over a dense grid of follower bearings and times: on F's circle
    about C, then (issue 14) behind L running straight down cell i+1, integrated."""
    rd, pm = geom.rd, geom.phi_max
    rf, gam = math.sqrt(R**2 - rd**2), math.asin(rd / R)
    phi = np.linspace(-pm, pm, n)[:, None]
    tau = np.linspace(0, 1, n)[None, :]
    theta = math.pi / 2 + phi - tau * (math.pi / 2 + phi - gam)
    cx, cy = R * np.cos(phi - gam - math.pi / 2), R * np.sin(phi - gam - math.pi / 2)
    x, y = cx + rf * np.cos(theta), cy + rf * np.sin(theta)
    a, b = -geom.r0, -geom.width / 2 - geom.r0
    arc = np.where(y <= b, np.abs(x - a), np.hypot(x - a, y - b)).min()
    # L at E: C + (R, 0); F where its arc ends
    tx, ty = _trailer_after_exit(cx[:, 0] + R, cy[:, 0], x[:, -1], y[:, -1], 4 * rd + 2, 2000)
    lane = np.where(ty <= b, np.abs(tx - a), np.hypot(tx - a, ty - b)).min()
    return float(min(arc, lane) - geom.r0)


@pytest.mark.parametrize("R", [1.3, 1.9, 2.6, 4.0])
def test_follower_clearance_is_the_swept_minimum(R: float) -> None:
    """The whole path (arc and tractrix) against an independent dense construction."""
    geom = TurnGeometry(0.2, 1.0, 1.0, 2.0, follower_offset=0.4)
    exact = float(follower_clearance(geom, np.array([R]))[0])
    brute = _swept_brute(geom, R)
    assert exact <= brute + 1e-12
    assert brute - exact <= BRUTE_ATOL


@pytest.mark.parametrize("Y", [0.0, 0.25])
def test_clearance_after_exit_is_the_swept_minimum(Y: float) -> None:
    """Issue 14: near the new lower end F is still in cell i at E; its tractrix sets the bound."""
    geom = TurnGeometry(0.2, 1.0, 1.0, 1.0, follower_offset=Y)
    for R in (1.42, 1.469, 1.5, 1.56):
        exact = float(follower_clearance(geom, np.array([R]))[0])
        brute = _swept_brute(geom, R)
        assert exact <= brute + 1e-12
        assert brute - exact <= BRUTE_ATOL


# ------------------------------------------------------------------ simulation oracle
def simulate(
    geom: TurnGeometry,
    R: NDArray[np.float64],
    y_f: NDArray[np.float64],
    *,
    steps: int = 2000,
    left: bool = False,
) -> dict[str, NDArray[np.float64]]:
    """RK4 of L on the circle (then straight down cell i+1) pulling F as a trailer.

    Built from the paper's text only: F at (-sqrt(rd^2 - y^2), y) heading at L, C = F +/-
    R_F (sin beta, -cos beta), L tangent to CL. Returns the worst wall margin (< 0: a hit),
    F's x at E and the deviation of F from its circle. ``left`` mirrors the world in y.
    """
    r0, rd, w, wn = geom.r0, geom.rd, geom.width, geom.next_width
    s = -1.0 if left else 1.0
    xf = -np.sqrt(rd**2 - y_f**2)
    beta = np.arctan2(-y_f, -xf)
    rf = np.sqrt(R**2 - rd**2)
    cx, cy = xf + s * rf * np.sin(beta), y_f - s * rf * np.cos(beta)
    np.testing.assert_allclose(np.hypot(cx, cy), R, rtol=1e-12)  # L is on the same circle
    th_l = np.arctan2(s * cx, -s * cy)
    t_e = np.maximum((th_l + s * np.pi / 2) * s, 0.0) * R
    z = np.stack([np.zeros_like(R), np.zeros_like(R), th_l, beta])

    def rhs(z: NDArray[np.float64], turning: bool) -> NDArray[np.float64]:
        w_l = -s / R if turning else np.zeros_like(R)
        return np.stack([np.cos(z[2]), np.sin(z[2]), w_l, np.sin(z[2] - z[3]) / rd])

    def margins(z: NDArray[np.float64]) -> NDArray[np.float64]:
        out = []
        for px, py in ((z[0], z[1]), (z[0] - rd * np.cos(z[3]), z[1] - rd * np.sin(z[3]))):
            py = s * py
            obst = np.hypot(np.maximum(px + r0, 0), np.maximum(py + w / 2 + r0, 0)) - r0
            out.append(np.minimum.reduce([obst, wn - px, w / 2 - py]))
        return np.minimum(*out)

    worst, circle_err = margins(z), np.zeros_like(R)
    for turning, h in ((True, t_e / steps), (False, np.full_like(R, (3 * rd + w) / steps))):
        for _ in range(steps):
            k1 = rhs(z, turning)
            k2 = rhs(z + h / 2 * k1, turning)
            k3 = rhs(z + h / 2 * k2, turning)
            k4 = rhs(z + h * k3, turning)
            z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            worst = np.minimum(worst, margins(z))
            if turning:
                fx, fy = z[0] - rd * np.cos(z[3]), z[1] - rd * np.sin(z[3])
                circle_err = np.maximum(circle_err, np.abs(np.hypot(fx - cx, fy - cy) - rf))
        if turning:
            x_f_e, y_l_e = z[0] - rd * np.cos(z[3]), s * z[1]
    return {"worst": worst, "x_f_at_E": x_f_e, "y_l_at_E": y_l_e, "circle_err": circle_err}


@pytest.mark.parametrize("case", FEASIBLE)
@pytest.mark.parametrize("left", [False, True])
def test_inside_the_interval_stays_clear(case: Case, left: bool) -> None:
    geom = TurnGeometry(*case[:4], follower_offset=case[4], left=left)
    res = turn_interval(geom)
    assert res.feasible and res.R_L_min is not None and res.R_L_max is not None
    assert res.R_L_min < res.R_L_max
    R, y = np.meshgrid(
        np.linspace(res.R_L_min, res.R_L_max, 7), np.linspace(-geom.offset, geom.offset, 7)
    )
    out = simulate(geom, R.ravel(), y.ravel(), left=left)
    assert out["circle_err"].max() < SIM_ATOL  # the trailer does run on its circle
    assert out["worst"].min() >= -SIM_ATOL  # both robots, on the arc and down the lane


#: Grid of R_L on which the simulated zero crossing of the issue-14 example is located.
TIGHT_GRID = np.linspace(1.45, 1.49, 401)


def test_tight_radius_is_the_exact_path_clearance() -> None:
    """Issue 14: straight behind, (0.2, 1, 1, 1) was [1.618, 2.0] by the hand-off x_F(E) >= 0.

    The RK4 trailer (arc, then straight) locates the true smallest safe R_L on a fine grid:
    the new R_L_min lies just above it, F is still in cell i at E there, and below it F hits.
    """
    geom = TurnGeometry(0.2, 1.0, 1.0, 1.0, follower_offset=0.0)
    res = turn_interval(geom)
    assert res.feasible and res.R_L_min is not None and res.R_L_max is not None
    assert res.min_bound_by == "corner"
    worst = simulate(geom, TIGHT_GRID, np.zeros_like(TIGHT_GRID))["worst"]
    safe = TIGHT_GRID[worst >= 0.0]
    assert safe.size and (worst[safe[0] <= TIGHT_GRID] >= 0.0).all()  # one crossing
    step = TIGHT_GRID[1] - TIGHT_GRID[0]
    assert safe[0] - step <= res.R_L_min <= safe[0] + step  # tight to the grid
    inside = simulate(geom, np.linspace(res.R_L_min, res.R_L_max, 9), np.zeros(9))
    assert inside["worst"].min() >= -SIM_ATOL
    assert inside["x_f_at_E"][0] < -0.1  # the old hand-off fails at the new lower end
    below = simulate(geom, np.array([res.R_L_min - 0.03]), np.zeros(1), steps=HIT_STEPS)
    assert below["worst"].min() < HIT


@pytest.mark.parametrize("case", FEASIBLE)
def test_well_outside_the_interval_hits(case: Case) -> None:
    geom = TurnGeometry(*case[:4], follower_offset=case[4])
    res = turn_interval(geom)
    assert res.R_L_min is not None and res.R_L_max is not None  # FEASIBLE cases
    y = np.linspace(-geom.offset, geom.offset, 5)
    R = np.repeat([1.1 * res.R_L_max, res.R_L_min - 0.3 * (res.R_L_min - geom.rd)], 5)
    worst = simulate(geom, R, np.tile(y, 2), steps=HIT_STEPS)["worst"]
    above, below = worst[:5], worst[5:]
    assert above.min() < HIT and below.min() < HIT


@pytest.mark.parametrize("case", FEASIBLE)
def test_next_exit_bounds_how_far_the_arc_may_reach(case: Case) -> None:
    """With the next cell's exit close to L's line, R_L_max is where E (the arc's end) would
    pass it: inside the interval the simulated E stays before it, above it some E passes."""
    free = TurnGeometry(*case[:4], follower_offset=case[4])
    base = turn_interval(free)
    assert base.R_L_min is not None and base.R_L_max is not None  # FEASIBLE cases
    y = np.linspace(-free.offset, free.offset, 9)
    reach = lambda R: np.abs(simulate(free, np.full(9, R), y)["y_l_at_E"]).max()  # noqa: E731
    room = 0.5 * (reach(base.R_L_min) + reach(base.R_L_max))
    geom = TurnGeometry(*case[:4], follower_offset=case[4], next_exit=float(room))
    res = turn_interval(geom)
    assert res.feasible and res.max_bound_by == "next_exit"
    assert res.R_L_min is not None and res.R_L_max is not None
    assert res.R_L_max < base.R_L_max
    for R in np.linspace(res.R_L_min, res.R_L_max, 5):
        out = simulate(geom, np.full(9, R), y)
        assert np.abs(out["y_l_at_E"]).max() <= room + SIM_ATOL
        assert out["worst"].min() >= -SIM_ATOL  # and the walls are still clear
    assert reach(res.R_L_max * (1 + 1e-3)) > room


def test_left_turn_is_the_mirror_image() -> None:
    for case in FEASIBLE:
        right = turn_interval(TurnGeometry(*case[:4], follower_offset=case[4]))
        left = turn_interval(TurnGeometry(*case[:4], follower_offset=case[4], left=True))
        assert (left.R_L_min, left.R_L_max) == (right.R_L_min, right.R_L_max)


# ------------------------------------------------------------------ the paper's (19)
def test_paper_interval_is_optimistic() -> None:
    """Errata: at the printed bounds of (19) the robots hit the walls (default example)."""
    geom = TurnGeometry(0.2, 1.0, 1.0, 1.0)
    lo, hi = paper_R_L_bounds(0.2, 1.0, 1.0, 1.0)
    assert lo is not None and hi is not None  # (18) is defined here
    y = np.linspace(-0.5, 0.5, 5)
    worst = simulate(geom, np.repeat([lo, hi], 5), np.tile(y, 2), steps=HIT_STEPS)["worst"]
    assert worst[:5].min() < HIT and worst[5:].min() < HIT
    assert turn_margins(geom, hi).outer_wall < 0  # the sign of R_Fw w/(2 rd) in (19)


def test_infeasible_reports_the_offset_that_makes_it_feasible() -> None:
    res = turn_interval(TurnGeometry(0.2, 1.0, 1.0, 2.0))
    assert not res.feasible and res.R_L_min is None and res.feasible_offset is not None
    ok = turn_interval(TurnGeometry(0.2, 1.0, 1.0, 2.0, follower_offset=res.feasible_offset))
    assert ok.feasible
    bad = TurnGeometry(0.2, 1.0, 1.0, 2.0, follower_offset=res.feasible_offset + 1e-3)
    assert not turn_interval(bad).feasible


def test_infeasible_without_any_offset() -> None:
    # cell i+1 too narrow for any R_L: even straight behind, the outer wall needs
    # R_L - r_d <= 0.4 while the corner needs R_L >= 1.469 (0.5 became feasible, issue 14)
    res = turn_interval(TurnGeometry(0.2, 1.0, 1.0, 0.4))
    assert not res.feasible and res.feasible_offset is None


@settings(max_examples=15, deadline=None, derandomize=True)
@given(st.floats(0.0, 0.5), st.floats(0.0, 0.5))
def test_a_tighter_offset_bound_widens_the_interval(y1: float, y2: float) -> None:
    small, large = sorted((y1, y2))
    a = turn_interval(TurnGeometry(0.2, 1.0, 1.0, 2.0, follower_offset=small))
    b = turn_interval(TurnGeometry(0.2, 1.0, 1.0, 2.0, follower_offset=large))
    if b.feasible:
        assert a.feasible
        assert a.R_L_min is not None and a.R_L_max is not None
        assert b.R_L_min is not None and b.R_L_max is not None
        # the lower end is set by the corner on an R_L grid anchored at the lane bound
        # (which moves with Y): the ends agree up to the grids' resolution, and the looser
        # interval's ends are safe for the tighter offset (exact margins)
        res = a.resolution + b.resolution
        assert a.R_L_min <= b.R_L_min + res and a.R_L_max >= b.R_L_max - res
        tight = TurnGeometry(0.2, 1.0, 1.0, 2.0, follower_offset=small)
        # (R_L_max is the bisection's end of the outer wall: its margin is -1 ulp-ish, as in
        # test_handover_shifts_every_wall_ahead_by_d)
        assert turn_margins(tight, b.R_L_min).worst >= 0
        assert turn_margins(tight, b.R_L_max).worst >= -1e-12


class _GeometryArgs(TypedDict, total=False):
    """The float fields of TurnGeometry, as keyword arguments."""

    r0: float
    rd: float
    width: float
    next_width: float
    follower_offset: float
    next_exit: float


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"r0": math.nan}, "r0"),
        ({"rd": math.inf}, "rd"),
        ({"width": -1.0}, "width"),
        ({"next_width": 0.0}, "next_width"),
        ({"rd": 0.3}, "rd"),
        ({"follower_offset": 0.6}, "follower_offset"),
        ({"next_exit": 0.0}, "next_exit"),
        ({"next_exit": math.nan}, "next_exit"),
        ({"follower_offset": math.nan}, "follower_offset"),
    ],
)
def test_bad_inputs_name_the_field(kwargs: _GeometryArgs, field: str) -> None:
    args = _GeometryArgs(r0=0.2, rd=1.0, width=1.0, next_width=1.0) | kwargs
    with pytest.raises(ParameterError, match=f"^{field}: got"):
        TurnGeometry(**args)


# ------------------------------------------------------------------ CLI
@pytest.fixture
def turn_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """Register only our command, so the test does not depend on the other commands."""
    monkeypatch.setattr(cli, "COMMAND_MODULES", ("viscert.cli.turn",))


BASE = ["turn", "--r0", "0.2", "--rd", "1", "--width", "1", "--next-width", "2"]


def test_cli_json_feasible(turn_only: None, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([*BASE, "--follower-offset", "0.25", "--json", "--left"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        "R_Fw",
        "R_Fw_paper",
        "R_L_min",
        "R_L_max",
        "R_L_min_paper",
        "R_L_max_paper",
        "feasible",
        "r0",
        "rd",
        "width",
        "next_width",
        "follower_offset",
        "turn",
    ):
        assert key in out
    assert out["feasible"] is True and out["turn"] == "left"
    res = turn_interval(TurnGeometry(0.2, 1.0, 1.0, 2.0, follower_offset=0.25))
    assert out["R_L_min"] == res.R_L_min and out["R_Fw_paper"] == paper_R_Fw(0.2, 1.0, 1.0)


def test_cli_infeasible_table(turn_only: None, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(BASE) == 1
    text = capsys.readouterr().out
    for key in ("R_Fw_paper", "R_L_min", "R_L_max", "feasible", "--follower-offset <="):
        assert key in text


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        (["--r0", "nan"], "r0"),
        (["--follower-offset", "0.9"], "follower_offset"),
        (["--rd", "-1"], "rd"),
    ],
)
def test_cli_bad_input(
    turn_only: None, capsys: pytest.CaptureFixture[str], extra: list[str], field: str
) -> None:
    assert cli.main([*BASE, *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"viscert: error: {field}:") and err.count("\n") == 1


def test_handover_shifts_every_wall_ahead_by_d() -> None:
    """Oracle: margins at handover d equal those at d = 0 with the walls moved d further."""
    from viscert.models.turning import turn_margins

    base = TurnGeometry(0.2, 1.5, 2.6, 2.6, follower_offset=0.35)
    moved = TurnGeometry(0.2, 1.5, 2.6, 2.6, follower_offset=0.35, handover=0.22)
    for R in (2.9, 3.3, 3.6):
        a, b = turn_margins(base, R), turn_margins(moved, R)
        assert b.handoff == pytest.approx(a.handoff - 0.22, abs=1e-12)
        assert b.outer_wall == pytest.approx(a.outer_wall + 0.22, abs=1e-12)
        assert b.top_wall == a.top_wall
        assert b.corner < a.corner  # the corner is closer to F's arc
    iv = turn_interval(moved)
    assert iv.R_L_min is not None and iv.R_L_max is not None
    assert turn_margins(moved, iv.R_L_min).worst >= -1e-9
    assert turn_margins(moved, iv.R_L_max).worst >= -1e-9


@pytest.mark.parametrize("case", FEASIBLE)
@pytest.mark.parametrize("bound_by_exit", [False, True])
def test_the_ends_of_the_interval_are_safe_themselves(case: Case, bound_by_exit: bool) -> None:
    """The interval is closed: at R_L_max (and R_L_min) every wall margin is >= 0 in the
    closed form, not 1 ulp negative (the first unsafe radius of a bisection is not safe).
    With ``bound_by_exit`` the next exit is put where the arc of the middle radius ends."""
    geom = TurnGeometry(*case[:4], follower_offset=case[4])
    if bound_by_exit:
        base = turn_interval(geom)
        assert base.R_L_min is not None and base.R_L_max is not None
        far = TurnGeometry(*case[:4], follower_offset=case[4], next_exit=100.0)
        reach = 100.0 - turn_margins(far, 0.5 * (base.R_L_min + base.R_L_max)).next_exit
        geom = TurnGeometry(*case[:4], follower_offset=case[4], next_exit=reach)
    res = turn_interval(geom)
    assert res.R_L_min is not None and res.R_L_max is not None
    assert not bound_by_exit or res.max_bound_by == "next_exit"
    for R in (res.R_L_min, res.R_L_max):
        m = turn_margins(geom, R)
        assert min(m.lane, m.outer_wall, m.top_wall, m.next_exit) >= 0.0, (R, m)
