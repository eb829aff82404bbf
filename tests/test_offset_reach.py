"""The box tube of viscert.mission.follower_tube: tries to break its soundness claim.

Oracles: the deterministic mission replay (its polar state and its |y_F| must lie in the
tube), brute-force Cartesian simulations of ``closed_loop_rhs`` under random and extremal
leader inputs drawn inside the schedule, the closed form phi(t) = phi0 exp(-k2 t) of the
line-of-sight law when w_L = 0, and the exit time of phi from the polar domain under a
constant w_L. The leader schedule is checked against a brute-force re-selection of each
window's samples.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from viscert.arithmetic.face_lifting import GUESS_FLOOR, STRICT_SLACK, FilippovIntervals
from viscert.arithmetic.interval import Interval, NumpyIntervals
from viscert.mission.follower_tube import (
    REACH_STEP,
    W_FLOOR,
    LeaderSchedule,
    Reach,
    leader_schedule,
    reach,
)
from viscert.mission.simulation import MissionTrace, simulate_mission
from viscert.mission.turns import corners, exit_events, start_box
from viscert.models.map_format import default_map
from viscert.models.numeric import (
    cartesian_to_polar,
    closed_loop_rhs,
    leader_frame,
    polar_to_cartesian,
    scenario_vector,
)
from viscert.models.parameters import Gains, LawKind, Scenario

FloatArray = NDArray[np.float64]

#: Gains and corner radius of the replayed mission on the default map.
REPLAY_GAINS = Gains(1.0, 1.14592)
REPLAY_R_L = {0: 3.4}
REPLAY_DT = 0.01
#: The stated w_L margin of the schedule, as the mission certifier uses it.
MARGIN = 1.25
#: Mission time [s] of the long tube: past the first corner's exit event (~26.6 s).
REPLAY_T_END = 28.0
#: The replay is integrated by DOP853 at rtol 1e-8, atol 1e-10 on states of order 3: its
#: global error stays below 1e-7 (the tube's margin over the replay is ~1e-4 after t = 0).
REPLAY_ATOL = 1e-7

#: Brute-force integration of the Cartesian closed loop, and its global error bound on
#: states of order 5 over a few seconds (with rtol 1e-11 the error is ~1e-10).
SIM_RTOL, SIM_ATOL = 1e-11, 1e-12
SIM_CONTAIN_ATOL = 1e-9
#: Start points on the corners of the start box are moved inward by this fraction of the
#: pad: polar -> Cartesian -> polar is exact to a few ulps only (~1e-15), far below it.
CORNER_SHRINK = 1e-6
#: Points recorded per constant-input piece of a brute-force simulation.
POINTS_PER_PIECE = 6

#: Float roundings of w.max() + pad - w.max() on values of order 1.
ROUNDING_ATOL = 1e-15


def _polar_series(x: FloatArray, y: FloatArray, beta: FloatArray, theta0: float) -> FloatArray:
    """Rows (rho, theta, phi) with theta unwrapped and put on the branch of ``theta0``."""
    rho, theta, phi = (np.asarray(v, dtype=np.float64) for v in cartesian_to_polar()(x, y, beta))
    theta = np.unwrap(theta)
    theta = theta + 2.0 * np.pi * np.round((theta0 - theta[0]) / (2.0 * np.pi))
    return np.column_stack([rho, theta, phi])


def _outside(tube: Reach, t: FloatArray, states: FloatArray) -> FloatArray:
    """Per sample, how far (>0: outside) the state is from the hull of the tube at t."""
    excess = np.empty_like(states)
    for n, (ti, x) in enumerate(zip(t, states, strict=True)):
        box = tube.hull(float(ti), float(ti))
        assert box is not None, f"the tube ends before t = {ti}"
        lo, hi = box
        excess[n] = np.maximum(lo - x, x - hi)
    return excess


def _outside_linear(tube: Reach, t: FloatArray, states: FloatArray) -> FloatArray:
    """As :func:`_outside` for the piecewise-linear B(t) the module docstring claims."""
    lo = np.column_stack([np.interp(t, tube.t, tube.lo[:, i]) for i in range(3)])
    hi = np.column_stack([np.interp(t, tube.t, tube.hi[:, i]) for i in range(3)])
    return np.maximum(lo - states, states - hi)


# --- 1. The deterministic replay lies in the tube -------------------------------------------


@pytest.fixture(scope="module")
def replay() -> tuple[Scenario, MissionTrace]:
    cm = default_map()
    scenario = dataclasses.replace(cm.scenario, gains=REPLAY_GAINS)
    trace = simulate_mission(cm, scenario, R_L=REPLAY_R_L, sample_dt=REPLAY_DT)
    return scenario, trace


@pytest.fixture(scope="module")
def replay_tube(replay) -> tuple[Reach, FloatArray]:
    """The tube follower_tube builds on its fallback path (start box, sampled schedule,
    margin), and its centre."""
    scenario, trace = replay
    cm = default_map()
    lo, hi = start_box(cm)
    schedule = leader_schedule(trace.t, trace.leader_inputs, margin=MARGIN)
    tube = reach(scenario.law.kind, scenario_vector(scenario), (lo, hi), schedule, REPLAY_T_END)
    return tube, 0.5 * (lo + hi)


def _replay_polar(trace: MissionTrace, theta0: float) -> tuple[FloatArray, FloatArray]:
    L, F = trace.leader, trace.follower
    x, y, beta = leader_frame()(L[:, 0], L[:, 1], L[:, 2], F[:, 0], F[:, 1], F[:, 2])
    return _polar_series(np.asarray(x), np.asarray(y), np.asarray(beta), theta0), np.asarray(y)


def test_replay_lies_in_tube(replay, replay_tube) -> None:
    """Every replay sample within the tube's horizon is in Reach.hull(t, t).

    The replay slides on rho = r_d from ~2.3 s (the Filippov set of sign()) and theta comes
    within 0.01 rad of the branch cut at -pi (the replay crosses it only after the horizon).
    """
    scenario, trace = replay
    tube, centre = replay_tube
    assert tube.failure is None
    assert tube.t[-1] >= REPLAY_T_END - REACH_STEP
    polar, _ = _replay_polar(trace, float(centre[1]))
    within = trace.t <= tube.t[-1]
    excess = _outside(tube, trace.t[within], polar[within])
    worst = excess.max(axis=0)
    assert np.all(worst <= REPLAY_ATOL), f"replay leaves the tube by {worst} (rho, theta, phi)"
    # The replay visits what makes the claim delicate: sliding on the switching surface.
    assert "slides" in " ".join(trace.events)
    assert np.abs(polar[within, 0] - scenario.formation.r_d).min() <= REPLAY_ATOL


def test_replay_lateral_offset_is_bounded(replay, replay_tube) -> None:
    """lateral_bound(t, t) >= the replay's |y_F| (from (2) directly) at every sample, and the
    corner's bound over its exit event covers the replay's offset there."""
    _, trace = replay
    tube, centre = replay_tube
    _, y_F = _replay_polar(trace, float(centre[1]))
    within = np.flatnonzero(trace.t <= tube.t[-1])
    bounds = np.array([tube.lateral_bound(float(trace.t[i]), float(trace.t[i])) for i in within])
    assert np.all(bounds >= np.abs(y_F[within]) - REPLAY_ATOL)
    events = exit_events(trace, default_map(), corners(default_map()))
    assert events, "the replay should reach the first corner"
    for event in events.values():
        value = tube.lateral_bound(event.t_before, event.t_after)
        assert value is not None
        assert value >= event.follower_offset - REPLAY_ATOL


# --- 2. Random and extremal leader inputs inside a hand-built schedule -----------------------

#: A synthetic schedule: 0.5 s windows with non-trivial, shifting u_L and w_L ranges.
SCHEDULE_WINDOW = 0.5
SCHEDULE_U = np.array(
    [
        [0.3, 0.5],
        [0.3, 0.3],
        [0.4, 0.5],
        [0.3, 0.45],
        [0.5, 0.5],
        [0.3, 0.5],
        [0.35, 0.4],
        [0.3, 0.5],
    ]
)
SCHEDULE_W = np.array(
    [
        [-0.3, 0.1],
        [0.0, 0.25],
        [-0.2, -0.05],
        [-0.1, 0.3],
        [0.05, 0.05],
        [-0.3, 0.3],
        [-0.25, 0.0],
        [0.1, 0.2],
    ]
)
#: Low k1 and a far start keep rho well above r_d (no switch of sign(r_d - rho)).
SYNTH_GAINS = Gains(0.3, 1.14592)
SYNTH_CENTRE = np.array([4.5, -3.0, 0.1])
SYNTH_PAD = np.array([0.02, 0.02, 0.02])
SYNTH_T_END = 4.0
#: Leader input choices per window: (u column, w column) held at a bound, or None: random
#: piecewise-constant values (a bound or uniform) on random sub-pieces.
EXTREMES = [(0, 0), (1, 1), (0, 1), (1, 0), None, None]
SEED = 20240611


def _synthetic_schedule() -> LeaderSchedule:
    edges = SCHEDULE_WINDOW * np.arange(len(SCHEDULE_U) + 1, dtype=np.float64)
    return LeaderSchedule(edges, SCHEDULE_U, SCHEDULE_W)


def _simulate(
    kind: LawKind,
    params: tuple[float, ...],
    start: FloatArray,
    schedule: LeaderSchedule,
    choice: tuple[int, int] | None,
    rng: np.random.Generator,
) -> tuple[FloatArray, FloatArray]:
    """(t, polar rows) of the Cartesian closed loop under piecewise-constant leader inputs."""
    rhs = closed_loop_rhs(kind)

    def f(_t: float, z: FloatArray, u_L: float, w_L: float) -> list[float]:
        return [float(v) for v in rhs(z[0], z[1], z[2], u_L, w_L, *params)]

    z = np.array(polar_to_cartesian(*start), dtype=np.float64)
    times, states = [], []
    for j in range(len(schedule.u)):
        a, b = schedule.edges[j], schedule.edges[j + 1]
        cuts = [a, b] if choice is not None else np.sort([a, b, *rng.uniform(a, b, 2)])
        for t0, t1 in itertools.pairwise(cuts):
            if choice is not None:
                u_L, w_L = schedule.u[j, choice[0]], schedule.w[j, choice[1]]
            else:
                u_L = rng.choice([*schedule.u[j], rng.uniform(*schedule.u[j])])
                w_L = rng.choice([*schedule.w[j], rng.uniform(*schedule.w[j])])
            sol = solve_ivp(
                f,
                (t0, t1),
                z,
                args=(float(u_L), float(w_L)),
                method="DOP853",
                rtol=SIM_RTOL,
                atol=SIM_ATOL,
                t_eval=np.linspace(t0, t1, POINTS_PER_PIECE),
            )
            assert sol.success, sol.message
            times.append(sol.t)
            states.append(sol.y.T)
            z = sol.y[:, -1]
    t, q = np.concatenate(times), np.concatenate(states)
    return t, _polar_series(q[:, 0], q[:, 1], q[:, 2], float(start[1]))


@pytest.mark.parametrize("kind", [LawKind.LOS, LawKind.LOS_MEASURED])
def test_random_leader_inputs_stay_in_tube(kind: LawKind) -> None:
    """Trajectories from the start box's corners and interior, under leader inputs held at
    the schedule's bounds or drawn inside them, stay in the tube at every window edge and at
    intermediate points -- in its hull and in the piecewise-linear B(t) it claims."""
    scenario = dataclasses.replace(default_map().scenario, gains=SYNTH_GAINS)
    params = scenario_vector(scenario)
    schedule = _synthetic_schedule()
    tube = reach(
        kind, params, (SYNTH_CENTRE - SYNTH_PAD, SYNTH_CENTRE + SYNTH_PAD), schedule, SYNTH_T_END
    )
    assert tube.failure is None
    rng = np.random.default_rng(SEED)
    signs = [np.array(c, dtype=np.float64) for c in itertools.product((-1.0, 1.0), repeat=3)]
    rho_min = np.inf
    for choice in EXTREMES:
        for corner in [*signs[::3], rng.uniform(-1.0, 1.0, 3)]:
            start = SYNTH_CENTRE + (1.0 - CORNER_SHRINK) * SYNTH_PAD * corner
            t, polar = _simulate(kind, params, start, schedule, choice, rng)
            assert np.all(np.isin(schedule.edges, t)), "every window edge is sampled"
            for excess in (_outside(tube, t, polar), _outside_linear(tube, t, polar)):
                worst = excess.max(axis=0)
                assert np.all(worst <= SIM_CONTAIN_ATOL), (
                    f"{choice=}, start {start}: leaves the tube by {worst}"
                )
            rho_min = min(rho_min, float(polar[:, 0].min()))
    # The sign() switch of (12a) at rho = r_d is never crossed, so np.sign in the Cartesian
    # right-hand side is the classical solution (no Filippov sliding to integrate).
    assert rho_min > scenario.formation.r_d


# --- 3. Closed form with w_L = 0 ------------------------------------------------------------

CLOSED_T_END = 6.0
CLOSED_PAD = 1e-9
#: Each face of phi moves with the rate at one end of its slab (the lower face: the start of
#: the step, the upper face: a step ahead), a first-order method: relative error
#: k2^2 h / 2 per unit time per face, k2^2 h t for the width. Allowed: twice that, with the
#: O(h^2) terms, as exp(2 k2^2 h t) - 1.
CLOSED_REL_RATE_FACTOR = 2.0


def _closed_form_tube(phi0: float, k2: float) -> Reach:
    scenario = dataclasses.replace(default_map().scenario, gains=Gains(1.0, k2))
    edges = np.array([0.0, 2.0, 4.0, CLOSED_T_END])
    u = np.array([[0.3, 0.3], [0.0, 0.5], [0.3, 0.3]])  # u_L does not enter phidot
    schedule = LeaderSchedule(edges, u, np.zeros((3, 2)))
    centre = np.array([3.0, -3.0, phi0])
    return reach(
        LawKind.LOS,
        scenario_vector(scenario),
        (centre - CLOSED_PAD, centre + CLOSED_PAD),
        schedule,
        CLOSED_T_END,
    )


@pytest.mark.parametrize("phi0", [0.4, -0.3, 0.0])
def test_phi_closed_form_without_leader_turn(phi0: float) -> None:
    """w_L = 0: phidot = -k2 phi exactly (LOS law), phi = phi0 exp(-k2 t); the tube holds
    it at every step and in between, and its phi width stays within the method's O(h) error
    (a grossly loose tube fails here). rho reaches r_d and slides: that must not leak in."""
    k2 = REPLAY_GAINS.k2
    tube = _closed_form_tube(phi0, k2)
    assert tube.failure is None
    assert tube.t[-1] >= CLOSED_T_END - REACH_STEP
    exact = phi0 * np.exp(-k2 * tube.t)
    assert np.all(tube.lo[:, 2] <= exact)
    assert np.all(exact <= tube.hi[:, 2])
    middles = 0.5 * (tube.t[:-1] + tube.t[1:])
    for tm, value in zip(middles, phi0 * np.exp(-k2 * middles), strict=True):
        box = tube.hull(float(tm), float(tm))
        assert box is not None
        assert box[0][2] <= value <= box[1][2]
    width = tube.hi[:, 2] - tube.lo[:, 2]
    relative = np.expm1(CLOSED_REL_RATE_FACTOR * k2**2 * REACH_STEP * tube.t)
    # Absolute part: the start box (as rounded), the strict slack and the slab's GUESS_FLOOR
    # overhang (slope error k2 h GUESS_FLOOR) on both faces, accumulated over t.
    absolute = width[0] + 2.0 * tube.t * (STRICT_SLACK + k2 * REACH_STEP * GUESS_FLOOR)
    allowed = np.abs(exact) * relative + absolute
    assert np.all(width <= allowed), (
        f"phi width exceeds the O(h) estimate by {np.max(width - allowed)}"
    )


# --- 4. The Filippov sign ------------------------------------------------------------------

EPS = 1e-3


def test_filippov_sign_includes_the_switching_surface() -> None:
    a = Interval(
        np.array([0.0, -EPS, 0.0, EPS, -2 * EPS]), np.array([EPS, 0.0, 0.0, 2 * EPS, -EPS])
    )
    value, smooth = FilippovIntervals.sign(a)
    np.testing.assert_array_equal(value.lo, [-1.0, -1.0, -1.0, 1.0, -1.0])
    np.testing.assert_array_equal(value.hi, [1.0, 1.0, 1.0, 1.0, -1.0])
    np.testing.assert_array_equal(smooth, [False, False, False, True, True])
    # The plain backend gives sign([0, e]) = [0, 1]: it misses the sliding values in [-1, 0).
    plain, _ = NumpyIntervals.sign(Interval(np.array([0.0]), np.array([EPS])))
    np.testing.assert_array_equal([plain.lo[0], plain.hi[0]], [0.0, 1.0])
    assert value.lo[0] < plain.lo[0]


# --- 5. The leader schedule ----------------------------------------------------------------


def _window_samples(t: FloatArray, j: int, edges: FloatArray) -> slice:
    """Brute force: the samples inside window j plus one neighbour on each side."""
    inside = [i for i in range(len(t)) if edges[j] <= t[i] <= edges[j + 1]]
    return slice(max(inside[0] - 1, 0), min(inside[-1] + 2, len(t)))


def _check_schedule(t: FloatArray, inputs: FloatArray, margin: float) -> LeaderSchedule:
    schedule = leader_schedule(t, inputs, margin=margin)
    assert schedule.edges[0] == 0.0
    assert schedule.edges[-1] >= t[-1]
    for i, ti in enumerate(t):
        windows = np.flatnonzero((schedule.edges[:-1] <= ti) & (ti <= schedule.edges[1:]))
        assert windows.size, f"sample t = {ti} is in no window"
        for j in windows:
            assert schedule.u[j, 0] <= inputs[i, 0] <= schedule.u[j, 1]
            assert schedule.w[j, 0] <= inputs[i, 1] <= schedule.w[j, 1]
    for j in range(len(schedule.u)):
        rows = _window_samples(t, j, schedule.edges)
        u, w = inputs[rows, 0], inputs[rows, 1]
        pad = (margin - 1.0) * np.abs(w).max() + W_FLOOR
        np.testing.assert_array_equal(schedule.u[j], [u.min(), u.max()])
        np.testing.assert_allclose(schedule.w[j, 1] - w.max(), pad, rtol=0, atol=ROUNDING_ATOL)
        np.testing.assert_allclose(w.min() - schedule.w[j, 0], pad, rtol=0, atol=ROUNDING_ATOL)
    return schedule


def test_schedule_of_the_replay(replay) -> None:
    _, trace = replay
    _check_schedule(trace.t, trace.leader_inputs, MARGIN)


@given(
    steps=st.lists(st.floats(0.01, 0.15), min_size=3, max_size=40),
    values=st.lists(st.tuples(st.floats(0.0, 0.5), st.floats(-0.3, 0.3)), min_size=41, max_size=41),
    margin=st.floats(1.0, 2.0),
)
def test_schedule_holds_every_sample(
    steps: list[float], values: list[tuple[float, float]], margin: float
) -> None:
    t = np.concatenate([[0.0], np.cumsum(steps)])
    _check_schedule(t, np.array(values[: len(t)]), margin)


def test_schedule_rejects_margin_below_one() -> None:
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="margin"):
        leader_schedule(t, np.zeros((11, 2)), margin=0.99)


def test_schedule_at_spanning_two_windows_is_the_hull() -> None:
    schedule = _synthetic_schedule()
    e = schedule.edges
    (u_lo, u_hi), (w_lo, w_hi) = schedule.at(e[1] + 0.1, e[2] + 0.1)
    assert (u_lo, u_hi) == (SCHEDULE_U[1:3, 0].min(), SCHEDULE_U[1:3, 1].max())
    assert (w_lo, w_hi) == (SCHEDULE_W[1:3, 0].min(), SCHEDULE_W[1:3, 1].max())
    # Inside one window: that window's row only.
    assert schedule.at(e[1] + 0.1, e[1] + 0.2) == (tuple(SCHEDULE_U[1]), tuple(SCHEDULE_W[1]))
    with pytest.raises(ValueError, match="time"):
        schedule.at(e[-1] + 0.1, e[-1] + 0.2)


# --- 6. Where the tube ends ----------------------------------------------------------------


def test_hull_is_none_beyond_the_tube() -> None:
    tube = _closed_form_tube(0.4, REPLAY_GAINS.k2)
    end = float(tube.t[-1])
    assert tube.hull(end, end) is not None
    assert tube.hull(end, end + REACH_STEP) is None
    assert tube.hull(-REACH_STEP, 0.0) is None
    assert tube.lateral_bound(end - REACH_STEP, end + REACH_STEP) is None


def test_fixed_law_is_not_attempted() -> None:
    scenario = default_map().scenario
    start = (np.array([3.0, -3.0, 0.0]), np.array([3.1, -2.9, 0.1]))
    tube = reach(LawKind.FIXED, scenario_vector(scenario), start, _synthetic_schedule(), 1.0)
    assert tube.failure is not None
    assert LawKind.FIXED.value in tube.failure
    assert tube.hull(0.0, REACH_STEP) is None


#: A constant leader turn rate that drives phi out of (-pi/2, pi/2): phi -> W / k2 > pi/2.
DOMAIN_W = 3.0


def test_tube_stops_where_phi_leaves_the_polar_domain() -> None:
    """With w_L = W constant, phi = (W / k2)(1 - exp(-k2 t)) from 0 reaches pi/2 at t_out;
    a sound tube holds phi, so it must stop (failure) no later than one step after t_out."""
    k2 = REPLAY_GAINS.k2
    scenario = dataclasses.replace(default_map().scenario, gains=REPLAY_GAINS)
    schedule = LeaderSchedule(
        np.array([0.0, 3.0]), np.array([[0.3, 0.3]]), np.array([[DOMAIN_W, DOMAIN_W]])
    )
    centre = np.array([3.0, -3.0, 0.0])
    tube = reach(
        LawKind.LOS,
        scenario_vector(scenario),
        (centre - CLOSED_PAD, centre + CLOSED_PAD),
        schedule,
        3.0,
    )
    t_out = -math.log(1.0 - 0.5 * math.pi * k2 / DOMAIN_W) / k2
    assert tube.failure is not None
    assert tube.failure.startswith("left the polar model's domain")
    assert tube.t[-1] <= t_out
    assert np.all(np.abs(tube.lo[:, 2]) < 0.5 * np.pi)
    assert np.all(np.abs(tube.hi[:, 2]) < 0.5 * np.pi)
    assert tube.hull(t_out + REACH_STEP, t_out + REACH_STEP) is None
