"""Enclosures behind the sampled-data certificate (:mod:`viscert.invariance.sampled_data`).

The speed bound over K, the measured box behind any command in effect on a box of dK (steps
1-2 of the argument in that module's docstring), and the enclosure of the sampled margin
(step 3) in outward-rounded float64 intervals and in arb. The programs are generated from
:mod:`viscert.models.sampled` (one symbolic source).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from flint import ctx
from viscert.arithmetic.arb import ARB_PRECISION, ArbIntervals, arb_box, arb_point
from viscert.arithmetic.interval import Interval, NumpyIntervals, point, scalar_interval
from viscert.arithmetic.interval_codegen import Program, compile_program, run
from viscert.models import symbols as s
from viscert.models.numeric import FaceModel, scenario_vector
from viscert.models.parameters import LawKind, Scenario
from viscert.models.sampled import (
    MEASURED,
    command_split,
    face_state,
    measured_command,
    state_rates,
)

#: Slack added to both reach-back radii (m, rad): covers the sample taken after the exit
#: instant when TAU = 0 (step 2 of the argument).
ETA = 1e-9
#: Pieces per coordinate of the box cover of K behind the speed bound (rho, phi, theta).
SPEED_COVER = (128, 8, 8)
#: The range of theta (free in the feed-forward and the speed bound).
THETA = (-math.pi, math.pi)


@dataclass(frozen=True)
class SampledPrograms:
    parts: Program  # (c, a_u, a_w, b_u, b_w) of free + SCENARIO
    state: Program  # (rho, phi) of free + SCENARIO
    command: Program  # (u_F, w_F) of MEASURED + SCENARIO


@cache
def sampled_programs(kind: LawKind, model: FaceModel) -> SampledPrograms:
    args = model.free + s.SCENARIO
    return SampledPrograms(
        parts=compile_program(command_split(model.face).parts(), args),
        state=compile_program(face_state(model.face), args),
        command=_command_program(kind),
    )


@cache
def _command_program(kind: LawKind) -> Program:
    return compile_program(measured_command(kind), MEASURED + s.SCENARIO)


@cache
def _rates_program() -> Program:
    args = (s.rho, s.theta, s.phi, s.u_F, s.w_F, s.u_L, s.w_L)
    return compile_program(state_rates(), args)


def _round_up(value: float, steps: int = 2) -> float:
    for _ in range(steps):
        value = math.nextafter(value, math.inf)
    return value


def _widen(a: Interval, r: float) -> Interval:
    """[lo - r, hi + r] rounded outward."""
    return Interval(
        np.nextafter(np.asarray(a.lo) - r, -np.inf), np.nextafter(np.asarray(a.hi) + r, np.inf)
    )


def _leader(scenario: Scenario) -> tuple[Interval, Interval]:
    u_lo, u_hi = scenario.leader.u_L_interval
    w = scenario.leader.w_LM
    return scalar_interval(u_lo, u_hi), scalar_interval(-w, w)


@dataclass(frozen=True)
class Spread:
    """What the argument feeds the proof: speed bounds, reach-back radii, measured spread."""

    v_rho: float
    v_phi: float
    reach_rho: float
    reach_phi: float
    d_rho: float  # reach_rho + E_R + ETA (rounded up)
    d_phi: float

    def to_json(self) -> dict[str, float]:
        return {
            "speed_bound_rho_mps": self.v_rho,
            "speed_bound_phi_radps": self.v_phi,
            "reach_back_rho_m": self.reach_rho,
            "reach_back_phi_rad": self.reach_phi,
            "measured_spread_rho_m": self.d_rho,
            "measured_spread_phi_rad": self.d_phi,
        }


def _command_hull(scenario: Scenario, rho: Interval, phi: Interval) -> tuple[Interval, Interval]:
    """Enclosure of (u_F, w_F) over measured (rho, phi) (theta and v_L free)."""
    u_box, w_box = _leader(scenario)
    theta = scalar_interval(THETA[0], THETA[1])
    consts = [point(v) for v in scenario_vector(scenario)]
    (u_F, w_F), _ = run(
        _command_program(scenario.law.kind),
        NumpyIntervals,
        [rho, phi, theta, u_box, w_box, *consts],
    )
    return u_F, w_F


def spread(scenario: Scenario) -> Spread:
    """Steps 1-2 of the argument: speed bounds over K and the measured spread (sound, float)."""
    t = scenario.time
    rho_lo, L_s, phi_lo, phi_hi = k_polar_box(scenario)
    e_r, e_phi = t.range_noise, t.bearing_noise
    m_rho = scalar_interval(rho_lo - e_r, L_s + e_r)
    m_phi = scalar_interval(phi_lo - e_phi, phi_hi + e_phi)
    u_F, w_F = _command_hull(scenario, _widen(m_rho, ETA), _widen(m_phi, ETA))
    n_r, n_p, n_t = SPEED_COVER
    edges = [
        np.linspace(a, b, n + 1)
        for (a, b), n in zip(((rho_lo, L_s), (phi_lo, phi_hi), THETA), SPEED_COVER, strict=True)
    ]
    # Outward by a few ulps: the cover must contain K whatever the rounding of the edges.
    edges = [np.concatenate(([_round_down(e[0])], e[1:-1], [_round_up(e[-1])])) for e in edges]
    r, p, th = np.meshgrid(*[np.arange(n) for n in (n_r, n_p, n_t)], indexing="ij")
    box = [Interval(e[i.ravel()], e[i.ravel() + 1]) for e, i in zip(edges, (r, p, th), strict=True)]
    u_box, w_box = _leader(scenario)
    (rho_dot, phi_dot), _ = run(
        _rates_program(), NumpyIntervals, [box[0], box[1], box[2], u_F, w_F, u_box, w_box]
    )
    v_rho = float(np.max(np.maximum(np.abs(rho_dot.lo), np.abs(rho_dot.hi))))
    v_phi = float(np.max(np.maximum(np.abs(phi_dot.lo), np.abs(phi_dot.hi))))
    h = t.horizon
    reach_rho, reach_phi = _round_up(v_rho * h), _round_up(v_phi * h)
    return Spread(
        v_rho=v_rho,
        v_phi=v_phi,
        reach_rho=reach_rho,
        reach_phi=reach_phi,
        d_rho=_round_up(_round_up(reach_rho + e_r) + ETA),
        d_phi=_round_up(_round_up(reach_phi + e_phi) + ETA),
    )


def _round_down(value: float, steps: int = 2) -> float:
    for _ in range(steps):
        value = math.nextafter(value, -math.inf)
    return value


def _margin(backend: Any, parts: Sequence[Any], u_F: Any, w_F: Any, lead: Sequence[Any]) -> Any:
    """c + a_u U + a_w W + worst leader vertex: sup of hdot over the command and leader sets."""
    c, a_u, a_w, b_u, b_w = parts
    u_LM, w_LM, zero, forward = lead
    u_term = backend.max(b_u, zero) if forward else backend.abs(b_u)
    total = backend.add(c, backend.mul(a_u, u_F))
    total = backend.add(total, backend.mul(a_w, w_F))
    total = backend.add(total, backend.mul(u_LM, u_term))
    return backend.add(total, backend.mul(w_LM, backend.abs(b_w)))


def _clip(a: Interval, lo: float, hi: float) -> Interval:
    """a intersected with [lo, hi] (an empty result cannot occur: a's centre lies in it)."""
    return Interval(np.clip(a.lo, lo, hi), np.clip(a.hi, lo, hi))


def k_polar_box(scenario: Scenario) -> tuple[float, float, float, float]:
    """(rho_lo, rho_hi, phi_lo, phi_hi) of a polar box containing K: the paper's
    [2 r_0 (or 0), L_s] x [-alpha, alpha], or a footprint's ranges and vertex bearings, each
    rounded outward (a footprint's polygon lies between its least and largest vertex bearing,
    and within its largest vertex range)."""
    footprint = scenario.footprint
    rho_lo = 2.0 * scenario.formation.r_0 if scenario.include_collision else 0.0
    if footprint is None:
        alpha = scenario.sensor.alpha
        return rho_lo, scenario.sensor.L_s, -alpha, alpha
    if scenario.collision_mode != "apex":
        rho_lo = _round_down(math.sqrt(footprint.min_range_squared()))
    far = [(x, y) for x, y in footprint.vertices if (x, y) != (0.0, 0.0)]
    bearings = [math.atan2(y, x) for x, y in far]
    return (
        rho_lo,
        _round_up(max(math.hypot(x, y) for x, y in far)),
        _round_down(min(bearings)),
        _round_up(max(bearings)),
    )


def _k_box(scenario: Scenario) -> tuple[float, float, float, float]:
    """(rho_lo, rho_hi, phi_lo, phi_hi) of a box containing K, widened by ETA (step 2)."""
    rho_lo, rho_hi, phi_lo, phi_hi = k_polar_box(scenario)
    return (
        _round_down(rho_lo - ETA),
        _round_up(rho_hi + ETA),
        _round_down(phi_lo - ETA),
        _round_up(phi_hi + ETA),
    )


def measured_box(
    scenario: Scenario, sp_: Spread, rho: Interval, phi: Interval
) -> tuple[Interval, Interval]:
    """The measured (rho, phi) behind any command in effect on a box of dK (steps 1-2).

    Refined per box: the path from the sample to the exit lies within the global radii R_g
    of the box and in K, and the commands along it were measured within 2 R_g (in K), so
    the *local* speed over that region bounds the reach-back radius, which is then at most
    R_g. The reach-back set is intersected with (a box around) K, then inflated by the noise.
    """
    t = scenario.time
    r_lo, r_hi, p_lo, p_hi = _k_box(scenario)
    h = t.horizon
    near_rho = _clip(_widen(rho, sp_.reach_rho), r_lo, r_hi)
    near_phi = _clip(_widen(phi, sp_.reach_phi), p_lo, p_hi)
    far_rho = _widen(_clip(_widen(rho, 2.0 * sp_.reach_rho), r_lo, r_hi), t.range_noise)
    far_phi = _widen(_clip(_widen(phi, 2.0 * sp_.reach_phi), p_lo, p_hi), t.bearing_noise)
    u_F, w_F = _command_hull(scenario, far_rho, far_phi)
    u_box, w_box = _leader(scenario)
    theta = scalar_interval(THETA[0], THETA[1])
    (rho_dot, phi_dot), _ = run(
        _rates_program(), NumpyIntervals, [near_rho, theta, near_phi, u_F, w_F, u_box, w_box]
    )
    v_rho = np.maximum(np.abs(rho_dot.lo), np.abs(rho_dot.hi))
    v_phi = np.maximum(np.abs(phi_dot.lo), np.abs(phi_dot.hi))
    reach_rho = np.minimum(np.nextafter(np.nextafter(v_rho * h, np.inf), np.inf), sp_.reach_rho)
    reach_phi = np.minimum(np.nextafter(np.nextafter(v_phi * h, np.inf), np.inf), sp_.reach_phi)
    rho_m = _widen(_clip(_widen(rho, reach_rho + ETA), r_lo, r_hi), t.range_noise)
    phi_m = _widen(_clip(_widen(phi, reach_phi + ETA), p_lo, p_hi), t.bearing_noise)
    return rho_m, phi_m


def float_bounds(
    programs: SampledPrograms, scenario: Scenario, sp_: Spread, lo: np.ndarray, hi: np.ndarray
) -> tuple[Interval, Interval, Interval]:
    """Enclosure of the sampled margin over boxes [lo, hi] (n x d), outward-rounded float,
    with the measured (rho, phi) boxes it was computed for."""
    consts = [point(v) for v in scenario_vector(scenario)]
    box = [Interval(lo[:, j], hi[:, j]) for j in range(lo.shape[1])]
    parts, _ = run(programs.parts, NumpyIntervals, [*box, *consts])
    (rho, phi), _ = run(programs.state, NumpyIntervals, [*box, *consts])
    n = lo.shape[0]
    rho = Interval(np.broadcast_to(rho.lo, (n,)), np.broadcast_to(rho.hi, (n,)))
    phi = Interval(np.broadcast_to(phi.lo, (n,)), np.broadcast_to(phi.hi, (n,)))
    rho_m, phi_m = measured_box(scenario, sp_, rho, phi)
    u_box, w_box = _leader(scenario)
    theta = scalar_interval(THETA[0], THETA[1])
    (u_F, w_F), _ = run(
        programs.command, NumpyIntervals, [rho_m, phi_m, theta, u_box, w_box, *consts]
    )
    lead = (
        point(scenario.leader.u_LM),
        point(scenario.leader.w_LM),
        point(0.0),
        scenario.leader.forward_only,
    )
    m = _margin(NumpyIntervals, parts, u_F, w_F, lead)
    return Interval(np.broadcast_to(m.lo, (n,)), np.broadcast_to(m.hi, (n,))), rho_m, phi_m


def arb_bound(
    programs: SampledPrograms,
    scenario: Scenario,
    measured: tuple[float, float, float, float],
    lo: Sequence[float],
    hi: Sequence[float],
    e_fixed: tuple[float, float] | None = None,
) -> Any:
    """The arb enclosure of the sampled margin over one box, for the measured box
    (rho_lo, rho_hi, phi_lo, phi_hi) the float search computed (sound: outward-rounded),
    or (``e_fixed``) for the measurement of the box's own point with that error."""
    with ctx.workprec(ARB_PRECISION):
        consts = [arb_point(v) for v in scenario_vector(scenario)]
        box = [arb_box(a, b) for a, b in zip(lo, hi, strict=True)]
        parts, _ = run(programs.parts, ArbIntervals, [*box, *consts])
        (rho, phi), _ = run(programs.state, ArbIntervals, [*box, *consts])
        if e_fixed is None:
            rho_m = arb_box(measured[0], measured[1])
            phi_m = arb_box(measured[2], measured[3])
        else:
            rho_m = ArbIntervals.add(rho, arb_point(e_fixed[0]))
            phi_m = ArbIntervals.add(phi, arb_point(e_fixed[1]))
        u_lo, u_hi = scenario.leader.u_L_interval
        w = scenario.leader.w_LM
        (u_F, w_F), _ = run(
            programs.command,
            ArbIntervals,
            [rho_m, phi_m, arb_box(*THETA), arb_box(u_lo, u_hi), arb_box(-w, w), *consts],
        )
        lead = (
            arb_point(scenario.leader.u_LM),
            arb_point(w),
            arb_point(0.0),
            scenario.leader.forward_only,
        )
        return _margin(ArbIntervals, parts, u_F, w_F, lead)
