"""Closed-loop mission simulation (Section IV-A, Figs. 6-7): leader plan + follower law (12).

Both robots are unicycles (1) integrated in the map frame with ``solve_ivp`` (DOP853, rtol
1e-8). F computes its inputs from its pose in L's frame and, for the feed-forward law, the
leader's actual (u_L, w_L) at that instant.

The numerical trap this module exists to avoid: the speed law (12a) contains
sgn(p . r1) u_LM, which switches where |r| = r_d, and F *slides* on that surface once the
formation has converged (the field on both sides points at it). A plain adaptive integrator
chatters there with ever smaller steps. Here every sign() of the symbolic law is factored,
each factor f_k becomes a mode sigma_k held constant between events at f_k = 0, and when both
sides point at the surface the Filippov equivalent sigma_k in (-1, 1) (fdot_k = 0; fdot_k is
affine in sigma_k) is used until it leaves [-1, 1]. The mode functions are generated from
:func:`viscert.models.closed_loop.cartesian_closed_loop`; a test checks them against
:func:`viscert.models.numeric.follower_inputs` with sigma_k = sign(f_k).

Every replay ends, and says how (:class:`viscert.invariance.budget.Outcome` in
``MissionTrace.outcome``): at the goal (EVENT), at the horizon (COMPLETED; the horizon follows
from the map, :func:`mission_horizon`), or cut short by its work :class:`Budget` (steps, wall
time), the event budget or a singular point. Large gains make the loop stiff (k1 = 1e6:
steps of ~1e-6 s), a huge R_L makes the corner arc last ~R_L / u_L: the budget, not the
horizon, ends those runs, and the caller reports them as cut short.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cache
from typing import cast

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from viscert.invariance.budget import (
    EVALUATIONS_PER_STEP,
    Budget,
    IntegrationStopped,
    Meter,
    Outcome,
)
from viscert.models import symbols as s
from viscert.models.cellmap import CellMap
from viscert.models.closed_loop import cartesian_closed_loop
from viscert.models.codegen import FloatArray
from viscert.models.kinematics import relative_dynamics
from viscert.models.leader_plan import EXIT_CAPTURE, LeaderPlan, corner_turn_rate, leader_plan
from viscert.models.numeric import leader_frame, scenario_vector, view_values
from viscert.models.parameters import LawKind, Scenario

RTOL = 1e-8
ATOL = 1e-10
#: Spacing of the recorded samples [s].
SAMPLE_DT = 0.05
#: Events after which the simulation gives up (a Zeno cascade of switches).
MAX_EVENTS = 5000
#: Samples a replay may record (memory and post-processing grow with them: 250,000 samples
#: are 2,500 s at the tuner's 0.01 s); more is a cut: steps. The corridor records ~6,000.
MAX_SAMPLES = 250_000
#: Samples per chunk of the vectorised wall distances (memory ~ chunk x number of walls).
CHUNK = 4096
#: Largest step as a fraction of goal_stop / u_L: events are seen as sign changes between
#: step ends, and the leader passes through the goal circle (it cannot stop), so a longer
#: step could jump over it (a 100-cell chain did, and ran to its horizon).
GOAL_STEP_FRACTION = 0.5
#: What the scalar (math-module) law raises where it is undefined (r = 0, overflow).
LAW_ERRORS = (ArithmeticError, ValueError)
#: Stated factor of the replay horizon over the nominal mission time of :func:`mission_horizon`
#: (the field's integral curves are longer than the chords between the exit midpoints, and
#: the heading transients add time).
HORIZON_FACTOR = 3.0
#: Default work budget of one mission replay: the built-in corridor takes ~160 steps (0.2 s);
#: 50,000 steps take ~20-40 s on a shared machine, below the wall-time backstop.
MISSION_BUDGET = Budget(max_steps=50_000, max_seconds=120.0)


def _scalar_wrap(a: float) -> float:
    return math.pi - math.fmod(math.fmod(math.pi - a, 2 * math.pi) + 2 * math.pi, 2 * math.pi)


_MATH = [{"wrap": _scalar_wrap}, "math"]


@dataclass(frozen=True)
class SwitchedLaw:
    """Follower law (12) with sign(f_k) replaced by modes sigma_k (scalar math callables)."""

    switches: tuple[sp.Expr, ...]
    #: (u_F, w_F) = inputs(x, y, beta, u_L, w_L, *sigma, *scenario)
    inputs: Callable[..., list[float]]
    #: (f_1, ...) = values(x, y, beta, *scenario)
    values: Callable[..., list[float]]
    #: (fdot_1, ...) = rates(x, y, beta, u_L, w_L, *sigma, *scenario) along (7)
    rates: Callable[..., list[float]]


def _canonical_signs(arg: sp.Expr, factors: list[sp.Expr], sigmas: list[sp.Symbol]) -> sp.Expr:
    """sign(arg) as +-prod sigma_k over its sign-relevant factors (registered in ``factors``)."""
    out: sp.Expr = sp.Integer(1)
    for f in sp.Mul.make_args(cast(sp.Expr, sp.factor(arg))):  # factor() is typed loosely
        if f.is_number:
            out *= sp.sign(f)
            continue
        base, exp = f.as_base_exp()
        if base.is_nonnegative or (exp.is_integer and exp.is_even):
            continue  # sign 1 wherever the law is defined
        if not exp.is_integer:
            base = f
        if base.could_extract_minus_sign():
            base, out = -base, -out
        if base not in factors:
            factors.append(base)
            sigmas.append(sp.Symbol(f"sigma_{len(sigmas)}", real=True))
        out *= sigmas[factors.index(base)]
    return out


@cache
def switched_law(kind: LawKind) -> SwitchedLaw:
    """The mode form of the follower law ``kind``, generated once."""
    loop = cartesian_closed_loop(kind)
    factors: list[sp.Expr] = []
    sigmas: list[sp.Symbol] = []
    u_F, w_F = (
        cast(  # replace() is typed Basic; an Expr stays an Expr
            sp.Expr,
            e.replace(
                lambda n: isinstance(n, sp.sign),
                lambda n: _canonical_signs(n.args[0], factors, sigmas),
            ),
        )
        for e in (loop.u_F, loop.w_F)
    )
    qdot = relative_dynamics((u_F, w_F))
    state = sp.Matrix(s.CARTESIAN_STATE)
    rates = [(sp.Matrix([f]).jacobian(state) * qdot)[0] for f in factors]
    full = (*s.CARTESIAN_STATE, *s.LEADER_INPUT, *sigmas, *s.SCENARIO)
    return SwitchedLaw(
        switches=tuple(factors),
        inputs=sp.lambdify(full, [u_F, w_F], modules=_MATH, cse=True),
        values=sp.lambdify((*s.CARTESIAN_STATE, *s.SCENARIO), factors, modules=_MATH),
        rates=sp.lambdify(full, rates, modules=_MATH, cse=True),
    )


@dataclass(frozen=True)
class MissionTrace:
    """Samples of a mission and its summary; poses are (x, y, theta) rows in the map frame.

    Clearances are distances to the walls inflated by r_0 (>= 0: no wall contact);
    ``occlusion`` marks samples whose segment F-L leaves the un-inflated free cells.
    ``max_h`` is the largest of h1, h2, h3 over the samples (<= 0: L in view, no contact).
    With a camera footprint (``scenario.footprint``) ``edge_h`` holds every edge's metres
    outside its line per sample and h1 = h2 = their maximum (the polygon test of
    :func:`viscert.models.numeric.view_values`, not the triangle's (9)); else ``edge_h`` is None.
    ``outcome`` says how the replay ended and ``outcome_reason`` why (the budget it used up,
    the horizon it reached); ``horizon`` is the one derived from the map (or given).
    """

    t: FloatArray
    leader: FloatArray
    follower: FloatArray
    leader_inputs: FloatArray
    follower_inputs: FloatArray
    h1: FloatArray
    h2: FloatArray
    h3: FloatArray
    leader_clearance: FloatArray
    follower_clearance: FloatArray
    separation: FloatArray
    occlusion: NDArray[np.bool_] = field(repr=False)
    reached_goal: bool
    events: tuple[str, ...]
    outcome: Outcome = Outcome.EVENT
    outcome_reason: str = "the leader reached the goal"
    horizon: float = math.inf
    steps: int = 0
    edge_h: FloatArray | None = None

    @property
    def cut_short(self) -> bool:
        """True when the replay ended for lack of budget or at a singularity."""
        return self.outcome.cut_short

    @property
    def max_h(self) -> float:
        """The largest h_k over the samples; a NaN h_k fails closed (inf: not in view)."""
        tops = np.array([self.h1.max(), self.h2.max(), self.h3.max()])
        return math.inf if np.isnan(tops).any() else float(tops.max())

    @property
    def min_wall_clearance(self) -> float:
        return float(min(self.leader_clearance.min(), self.follower_clearance.min()))

    @property
    def min_separation(self) -> float:
        return float(self.separation.min())

    @property
    def occluded(self) -> bool:
        return bool(self.occlusion.any())

    @property
    def max_leader_turn_rate(self) -> float:
        return float(np.abs(self.leader_inputs[:, 1]).max())

    @property
    def max_follower_speed(self) -> float:
        """max |u_F| over the samples [m/s]."""
        return float(np.abs(self.follower_inputs[:, 0]).max())

    @property
    def max_follower_turn_rate(self) -> float:
        """max |w_F| over the samples [rad/s]."""
        return float(np.abs(self.follower_inputs[:, 1]).max())

    def summary(self) -> dict[str, float | bool | str]:
        return {
            "outcome": self.outcome.value,
            "outcome_reason": self.outcome_reason,
            "horizon": self.horizon,
            "steps": self.steps,
            "max_h": self.max_h,
            "min_wall_clearance": self.min_wall_clearance,
            "min_separation": self.min_separation,
            "occluded": self.occluded,
            "reached_goal": self.reached_goal,
            "max_leader_turn_rate": self.max_leader_turn_rate,
            "max_follower_speed": self.max_follower_speed,
            "max_follower_turn_rate": self.max_follower_turn_rate,
            "duration": float(self.t[-1]),
        }


@dataclass
class _Mode:
    """The discrete state between events (mutable, private to one simulation)."""

    leg: int
    turning: float | None  # w_Lc while in a corner turn, else None (field (17))
    sigma: list[float]
    sliding: int | None  # index of the switch F slides on
    #: heading target of the lambda_1 point turn (u_L = 0, |w_L| = w_LM) before the arc
    orient: float | None = None


class _Mission:
    """One simulation: the hybrid right-hand side, its events and the mode updates."""

    def __init__(self, cellmap: CellMap, scenario: Scenario, plan: LeaderPlan) -> None:
        self.map, self.plan, self.w_LM = cellmap, plan, scenario.leader.w_LM
        self.r_d = scenario.formation.r_d
        self.law = switched_law(scenario.law.kind)
        self.params = scenario_vector(scenario)
        self.events: list[str] = []
        self.t = 0.0

    def start(self, z: FloatArray, mode: _Mode) -> None:
        """Called once at t = 0 (a sampled follower takes its first sample)."""

    def next_tick(self, t: float) -> float:
        """The next instant after ``t`` at which the follower's command changes by itself
        (a sampled follower; inf for the continuous-time law)."""
        return math.inf

    def tick(self, t: float, z: FloatArray, mode: _Mode) -> None:
        """The follower's update at a tick (nothing in continuous time)."""

    def replay_note(self) -> str:
        """How the follower ran, for the replay's events ("": the continuous-time law)."""
        return ""

    def recorded_inputs(
        self, t: float, z: FloatArray, mode: _Mode
    ) -> tuple[tuple[float, float], list[float]]:
        """The inputs at the recorded sample (t, z) (the held command for a sampled F)."""
        return self.inputs(z, mode)

    def relative(self, z: FloatArray) -> tuple[float, float, float]:
        """(2): F's position in L's frame and beta = theta_F - theta_L."""
        x, y, beta = leader_frame()(*z[:6])
        return float(x), float(y), float(beta)

    def leader_input(self, z: FloatArray, mode: _Mode) -> tuple[float, float]:
        u = self.plan.u_L
        if mode.orient is not None:
            assert mode.turning is not None  # orient is only set in a corner turn (update)
            return 0.0, math.copysign(self.w_LM, mode.turning)
        if mode.turning is not None:
            return u, mode.turning
        return u, self.plan.legs[mode.leg].turn_rate(z[0], z[1], z[2], u, self.plan.k_L)

    def sigma(self, q: tuple[float, ...], v_L: tuple[float, float], mode: _Mode) -> list[float]:
        """The modes, with the Filippov equivalent on the sliding switch."""
        sig = list(mode.sigma)
        j = mode.sliding
        if j is not None:
            sig[j] = 0.0
            a = self.law.rates(*q, *v_L, *sig, *self.params)[j]
            sig[j] = 1.0
            b = self.law.rates(*q, *v_L, *sig, *self.params)[j] - a
            sig[j] = -a / b if b != 0.0 else 0.0
        return sig

    def inputs(self, z: FloatArray, mode: _Mode) -> tuple[tuple[float, float], list[float]]:
        v_L = self.leader_input(z, mode)
        q = self.relative(z)
        return v_L, self.law.inputs(*q, *v_L, *self.sigma(q, v_L, mode), *self.params)

    def rhs(self, _t: float, z: FloatArray, mode: _Mode) -> list[float]:
        (u_L, w_L), (u_F, w_F) = self.inputs(z, mode)
        return [
            u_L * math.cos(z[2]),
            u_L * math.sin(z[2]),
            w_L,
            u_F * math.cos(z[5]),
            u_F * math.sin(z[5]),
            w_F,
        ]

    def event_functions(self, mode: _Mode) -> list[tuple[str, Callable[..., float], float]]:
        """(name, g(t, z), direction) of every event that ends the current mode."""
        legs, k = self.plan.legs, mode.leg
        leg = legs[k]
        (mx, my), (nx, ny) = leg.centre, leg.exit_face.normal
        out: list[tuple[str, Callable[..., float], float]] = []
        turn = math.copysign(1.0, mode.turning) if mode.turning is not None else 0.0
        stop = self.plan.goal_stop
        if mode.orient is not None:
            aim = mode.orient
            out.append(("lambda1", lambda t, z: _scalar_wrap(z[2] - aim), turn))
        elif mode.turning is not None:
            target = legs[k].direction
            out.append(("E", lambda t, z: _scalar_wrap(z[2] - target), turn))
        elif k == len(legs) - 1:
            out.append(("goal", lambda t, z: math.hypot(z[0] - mx, z[1] - my) - stop, -1.0))
        else:  # hand over EXIT_CAPTURE before the exit face, where (17) is still regular
            out.append(
                ("exit", lambda t, z: nx * (z[0] - mx) + ny * (z[1] - my) + EXIT_CAPTURE, 1.0)
            )
        for i in range(len(mode.sigma)):
            if i == mode.sliding:
                for bound in (1.0, -1.0):
                    event = self._sliding_event(i, mode, bound)
                    out.append((f"leave{i}{bound:+.0f}", event, bound))
            else:
                out.append((f"switch{i}", self._switch_event(i), -mode.sigma[i]))
        return out

    def _switch_event(self, i: int) -> Callable[..., float]:
        return lambda t, z: self.law.values(*self.relative(z), *self.params)[i]

    def _sliding_event(self, i: int, mode: _Mode, bound: float) -> Callable[..., float]:
        def g(t: float, z: FloatArray) -> float:
            q = self.relative(z)
            return self.sigma(q, self.leader_input(z, mode), mode)[i] - bound

        return g

    def update(self, name: str, t: float, z: FloatArray, mode: _Mode) -> bool:
        """Apply the event ``name``; True when the mission is over."""
        legs = self.plan.legs
        if name == "goal":
            self.events.append(f"{t:.3f}: leader reached the goal")
            return True
        if name == "exit":
            nxt = legs[mode.leg + 1]
            radius = legs[mode.leg].turn_radius
            mode.leg += 1
            if radius is not None:
                w_next = nxt.turn_rate(z[0], z[1], z[2], self.plan.u_L, self.plan.k_L)
                mode.turning = corner_turn_rate(w_next, self.plan.u_L, radius)
                mode.orient = lambda_1_heading(z[2], mode.turning, radius, self.r_d)
            self.events.append(
                f"{t:.3f}: leader enters '{nxt.cell_name}'"
                + ("" if radius is None else f", corner turn R_L = {radius:g} m")
            )
        elif name == "lambda1":
            mode.orient = None
        elif name == "E":
            mode.turning = None
            cell = legs[mode.leg].cell_name
            self.events.append(f"{t:.3f}: leader at E, tracks the field of '{cell}'")
        elif name.startswith("leave"):
            i = int(name[5:-2])
            mode.sliding, mode.sigma[i] = None, float(name[-2:])
            self.events.append(f"{t:.3f}: follower leaves {self.law.switches[i]} = 0")
        else:
            self.t = t
            self._switch(int(name[6:]), z, mode)
        return False

    def _switch(self, i: int, z: FloatArray, mode: _Mode) -> None:
        """F reaches f_i = 0: cross, or slide when both sides point at the surface."""
        q, v_L = self.relative(z), self.leader_input(z, mode)
        sig = self.sigma(q, v_L, mode)
        rates = []
        for side in (1.0, -1.0):
            sig[i] = side
            rates.append(self.law.rates(*q, *v_L, *sig, *self.params)[i])
        up, down = rates
        if up < 0.0 < down and mode.sliding is None:
            mode.sliding = i
            self.events.append(f"{self.t:.3f}: follower slides on {self.law.switches[i]} = 0")
        elif up > 0.0 and down > 0.0:
            mode.sigma[i] = 1.0
        elif up < 0.0 and down < 0.0:
            mode.sigma[i] = -1.0
        else:
            mode.sigma[i] = -mode.sigma[i]


def mission_horizon(cellmap: CellMap, plan: LeaderPlan) -> float:
    """The replay horizon [s]: HORIZON_FACTOR times the nominal mission time of the map.

    Nominal: the chords start -> exit midpoints -> goal at the cruise speed u_L (17a), each
    corner arc (R_L times the angle between the exit normals) at u_L, each lambda_1 point
    turn (at most pi / 2) at w_LM, and one heading time constant 1 / k_L (17b) per leg.
    Infinite only when a term overflows (R_L = 1e308): the work budget ends that run.
    """
    u, w = plan.u_L, cellmap.scenario.leader.w_LM
    start = cellmap.start_leader
    points = [(start.x, start.y), *(leg.centre for leg in plan.legs)]
    chords = sum(math.dist(a, b) for a, b in itertools.pairwise(points))
    nominal = chords / u + len(plan.legs) / plan.k_L
    for leg, nxt in itertools.pairwise(plan.legs):
        if leg.turn_radius is not None:
            (ax, ay), (bx, by) = leg.exit_face.normal, nxt.exit_face.normal
            angle = math.acos(max(-1.0, min(1.0, ax * bx + ay * by)))
            nominal += leg.turn_radius * angle / u + 0.5 * math.pi / w
    return HORIZON_FACTOR * nominal


def simulate_mission(
    cellmap: CellMap,
    scenario: Scenario | None = None,
    *,
    R_L: float | Mapping[int, float],
    t_max: float | None = None,
    sample_dt: float = SAMPLE_DT,
    budget: Budget = MISSION_BUDGET,
) -> MissionTrace:
    """Simulate the map's mission in closed loop; deterministic (unless the wall time cuts it).

    ``scenario`` (default: the map's) gives the follower law, gains and sensor; ``R_L`` the
    corner turning radii (see :func:`viscert.models.leader_plan.leader_plan`). The run ends when
    L is within ``goal_stop`` of the goal (``reached_goal``, outcome EVENT), at the horizon
    ``t_max`` [s] (default :func:`mission_horizon`; outcome COMPLETED), or when ``budget``
    (steps, wall seconds), MAX_EVENTS or a singular point stops it (``outcome`` and
    ``outcome_reason`` say which). Never raises for a run that cannot finish.
    """
    scenario = cellmap.scenario if scenario is None else scenario
    plan = leader_plan(cellmap, R_L)
    horizon = mission_horizon(cellmap, plan) if t_max is None else float(t_max)
    if scenario.time.continuous:
        sim = _Mission(cellmap, scenario, plan)
    else:  # the follower as the robot runs it: held, delayed commands from noisy samples
        from viscert.mission.sampled_replay import SampledMission

        sim = cast(_Mission, SampledMission(cellmap, scenario, plan))  # a subclass
    meter = Meter(budget)
    L, F = cellmap.start_leader, cellmap.start_follower
    z = np.array([L.x, L.y, L.theta, F.x, F.y, F.theta])
    q0 = sim.relative(z)
    mode = _Mode(0, None, [1.0 if v >= 0 else -1.0 for v in sim.law.values(*q0, *sim.params)], None)
    sim.start(z, mode)
    times, states, modes = [0.0], [z], [_copy(mode)]
    t, reached = 0.0, False
    outcome, why = Outcome.COMPLETED, f"reached the horizon {horizon:.4g} s before the goal"

    def rates(tt: float, zz: FloatArray, m: _Mode) -> list[float]:
        out = sim.rhs(tt, zz, m)
        meter.evaluation(out)
        return out

    events_seen = 0
    while events_seen < MAX_EVENTS:
        named = sim.event_functions(mode)
        events = []
        for _, g, direction in named:
            g.terminal, g.direction = True, direction  # type: ignore[attr-defined]
            events.append(g)
        frozen = _copy(mode)
        try:
            meter.check()  # the wall time also runs between segments (events, samples)
            tick = sim.next_tick(t)
            sol = solve_ivp(
                lambda tt, zz, m=frozen: rates(tt, zz, m),
                (t, min(horizon, tick)),
                z,
                method="DOP853",
                rtol=RTOL,
                atol=ATOL,
                events=events,
                dense_output=True,
                max_step=GOAL_STEP_FRACTION * plan.goal_stop / plan.u_L,
            )
        except IntegrationStopped as stop:  # the samples since the last event are lost
            outcome, why = stop.outcome, f"{stop.reason} (after t = {t:.4g} s)"
            break
        except LAW_ERRORS as err:  # the scalar law (math module) at a singular point
            outcome, why = Outcome.SINGULAR, f"the law fails: {err!r} (after t = {t:.4g} s)"
            break
        t_end = float(sol.t[-1])
        grid = _samples(t, t_end, sample_dt)[: max(0, MAX_SAMPLES + 1 - len(times))]
        if grid.size:
            times.extend(grid.tolist())
            states.extend(sol.sol(grid).T)
            modes.extend([frozen] * grid.size)
        if len(times) > MAX_SAMPLES:
            outcome = Outcome.CUT_STEPS
            why = f"sample budget of {MAX_SAMPLES} samples used up (at t = {times[-1]:.4g} s)"
            break
        if sol.status == -1:
            outcome, why = Outcome.SINGULAR, f"integrator: {sol.message} (at t = {t_end:.4g} s)"
            break
        if sol.status == 0 and t_end < horizon:  # a tick of the sampled follower
            t, z = t_end, sol.y[:, -1]
            sim.tick(t, z, mode)
            continue
        if sol.status == 0:  # the horizon
            if times[-1] != t_end:
                times.append(t_end)
                states.append(sol.y[:, -1])
                modes.append(frozen)
            break
        hit = [i for i, te in enumerate(sol.t_events) if te.size]
        t, z = float(sol.t_events[hit[0]][0]), sol.y_events[hit[0]][0]
        times.append(t)
        states.append(z)
        modes.append(frozen)
        events_seen += 1
        if any(sim.update(named[i][0], t, z, mode) for i in hit):
            reached, outcome, why = True, Outcome.EVENT, "the leader reached the goal"
            break
    else:  # the while condition failed: no break
        outcome, why = Outcome.CUT_STEPS, f"event budget of {MAX_EVENTS} events (Zeno switching)"
    if sim.replay_note():
        sim.events.append(f"{times[-1]:.3f}: {sim.replay_note()}")
    if outcome is not Outcome.EVENT:
        sim.events.append(f"{times[-1]:.3f}: replay ended: {outcome.value}: {why}")
    steps = meter.evaluations // EVALUATIONS_PER_STEP
    ending = (outcome, why, horizon, steps)
    return _trace(sim, np.array(times), np.array(states), modes, scenario, reached, ending)


def _samples(t0: float, t1: float, dt: float) -> FloatArray:
    """The sample times k dt in (t0, t1] (generated per segment: the horizon may be huge)."""
    grid = np.arange(math.floor(t0 / dt), math.floor(t1 / dt) + 2) * np.float64(dt)
    return grid[(grid > t0) & (grid <= t1)]


def _chunked(fn: Callable[..., FloatArray], *columns: FloatArray) -> FloatArray:
    """``fn`` over the samples in chunks of CHUNK (its temporaries are samples x walls)."""
    n = columns[0].shape[0]
    parts = [fn(*(c[i : i + CHUNK] for c in columns)) for i in range(0, n, CHUNK)]
    return np.concatenate(parts) if parts else fn(*columns)


def _copy(mode: _Mode) -> _Mode:
    return _Mode(mode.leg, mode.turning, list(mode.sigma), mode.sliding, mode.orient)


def lambda_1_heading(theta: float, w_turn: float, R_L: float, r_d: float) -> float | None:
    """Heading tangent lambda_1 to CL (Section IV, Fig. 5), C beside a trailer straight behind.

    With F at r_d behind L and C = F + R_F (right normal) (R_F = sqrt(R_L^2 - r_d^2)), the
    tangent to CL is L's heading turned by gamma = asin(r_d / R_L) towards the turn -- the
    geometry of :mod:`viscert.models.turning`. None when R_L <= r_d (no such circle: turn at once).
    """
    if r_d >= R_L:
        return None
    return theta + math.copysign(math.asin(r_d / R_L), w_turn)


def _trace(
    sim: _Mission,
    t: FloatArray,
    z: FloatArray,
    modes: list[_Mode],
    scenario: Scenario,
    reached: bool,
    ending: tuple[Outcome, str, float, int],
) -> MissionTrace:
    order = np.argsort(t, kind="stable")
    t, z = t[order], z[order]
    modes = [modes[i] for i in order]
    v_L, v_F, rel = [], [], []
    for tt, zz, m in zip(t, z, modes, strict=True):
        try:
            a, b = sim.recorded_inputs(float(tt), zz, m)
        except LAW_ERRORS:  # the state where a singular replay stopped: no inputs there
            a, b = (math.nan, math.nan), [math.nan, math.nan]
        v_L.append(a)
        v_F.append(b)
        rel.append(sim.relative(zz))
    x, y, beta = np.array(rel).T
    h1, h2, h3, edges = view_values(scenario, x, y, beta)
    cm = sim.map
    return MissionTrace(
        t=t,
        leader=z[:, :3],
        follower=z[:, 3:],
        leader_inputs=np.array(v_L),
        follower_inputs=np.array(v_F),
        h1=np.asarray(h1),
        h2=np.asarray(h2),
        h3=np.asarray(h3),
        leader_clearance=_chunked(cm.clearance, z[:, 0], z[:, 1]),
        follower_clearance=_chunked(cm.clearance, z[:, 3], z[:, 4]),
        separation=np.hypot(z[:, 3] - z[:, 0], z[:, 4] - z[:, 1]),
        occlusion=cm.line_of_sight_blocked(z[:, 3], z[:, 4], z[:, 0], z[:, 1]),
        reached_goal=reached,
        events=tuple(sim.events),
        outcome=ending[0],
        outcome_reason=ending[1],
        horizon=ending[2],
        steps=ending[3],
        edge_h=edges,
    )
