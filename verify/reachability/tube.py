"""Finite-horizon tubes: is K kept on [0, T] from a start box, for EVERY admissible leader?

The start box |x - X|, |y - Y|, |beta - BETA| <= d is enclosed in polar coordinates by
outward-rounded interval arithmetic, then carried forward by the Müller box tube of
:mod:`viscert.arithmetic.face_lifting` on the polar closed loop (the leader input is the
whole box, so the tube holds every admissible leader signal; sign() switches enter as their
Filippov set). On each step the tube lies in the hull of the step's end boxes; the step is
*kept* when that hull lies in K with a stated slack. ``proved_until`` is the end of the last
kept step. If the tube stops short of T, the worst-leader search (screen + CasADi, every
result replayed with the exact law) looks for an actual loss from the box centre and corners.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from functools import cache
from typing import Any, cast

import numpy as np
import sympy as sp
from viscert.arithmetic.face_lifting import lift
from viscert.arithmetic.interval import FloatArray, Interval, NumpyIntervals
from viscert.arithmetic.interval_codegen import Program, compile_program
from viscert.models import symbols as s
from viscert.models.closed_loop import polar_closed_loop
from viscert.models.numeric import polar_to_cartesian, scenario_vector
from viscert.models.parameters import LawKind, Scenario

#: Step h [s] of the box tube.
TUBE_STEP = 0.01
#: Budgets: steps and wall time of one tube.
MAX_TUBE_STEPS = 20_000
MAX_TUBE_SECONDS = 30.0
#: Slack [m, rad] by which a tube box must lie inside K (covers float cos / products).
KEEP_SLACK = 1e-9
#: Outward widening of the polar start box [m, rad].
START_WIDENING = 1e-12
#: Wall time [s] for all the tubes of a box file; boxes not reached stay unknown.
MAX_BOXES_SECONDS = 120.0


@cache
def polar_program(kind: LawKind) -> Program:
    """Interval program of the polar closed loop f(rho, theta, phi, u_L, w_L, *scenario)."""
    rates = polar_closed_loop(kind).rates
    exprs = [cast(sp.Expr, r) for r in rates]  # a Matrix element of the rates column is an Expr
    return compile_program(exprs, (*s.POLAR_STATE, *s.LEADER_INPUT, *s.SCENARIO))


def _scalar(value: float) -> FloatArray:
    """``value`` as a float64 scalar, typed as the array it broadcasts like."""
    return cast(FloatArray, np.float64(value))


def polar_box(
    centre: tuple[float, float, float], radius: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`cartesian_box` of |x - X|, |y - Y|, |beta - BETA| <= radius."""
    lower = tuple(c - radius for c in centre)
    upper = tuple(c + radius for c in centre)
    return cartesian_box(lower, upper)  # type: ignore[arg-type]


def cartesian_box(
    lower: tuple[float, float, float], upper: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray] | None:
    """An enclosure (lo, hi) of (rho, theta, phi) over the Cartesian box lower <= (x, y,
    beta) <= upper; None if it contains L (rho = 0) or its bearing interval is not inside
    (-pi, pi).

    theta is represented as psi + pi with psi = atan2(-y, -x) (no branch cut behind L,
    where followers are); the closed loop is 2 pi-periodic in theta, so any representative
    is valid. phi = psi - beta, shifted by a multiple of 2 pi into (-pi, pi), where wrap() is
    the identity.
    """
    iv = NumpyIntervals
    x, y, beta = (Interval(_scalar(a), _scalar(b)) for a, b in zip(lower, upper, strict=True))
    x, y, beta = (_widen(v) for v in (x, y, beta))
    if x.lo <= 0.0 <= x.hi and y.lo <= 0.0 <= y.hi:
        return None
    rho = iv.sqrt(iv.add(iv.mul(x, x), iv.mul(y, y)))
    psi, smooth = iv.atan2(iv.neg(y), iv.neg(x))
    if not bool(np.all(smooth)):
        # F ahead of L: the cut of atan2(-y, -x) is in the box; use theta = atan2(y, x).
        theta, smooth = iv.atan2(y, x)
        if not bool(np.all(smooth)):
            return None
        psi = iv.add(theta, iv.neg(iv.const(sp.pi)))
    theta = iv.add(psi, iv.const(sp.pi))
    phi = iv.add(psi, iv.neg(beta))
    turns = round(0.5 * float(phi.lo + phi.hi) / math.pi / 2.0)
    if turns:  # wrap() by an exact multiple of 2 pi (outward rounded constant)
        phi = iv.add(phi, iv.mul(iv.const(sp.Integer(-2 * turns)), iv.const(sp.pi)))
    if not (-math.pi < float(phi.lo) and float(phi.hi) < math.pi):
        return None
    lo = np.array([float(rho.lo), float(theta.lo), float(phi.lo)])
    hi = np.array([float(rho.hi), float(theta.hi), float(phi.hi)])
    return lo - START_WIDENING, hi + START_WIDENING


def _widen(a: Interval) -> Interval:
    return Interval(np.nextafter(a.lo, -np.inf), np.nextafter(a.hi, np.inf))


def box_in_k(scenario: Scenario, lo: np.ndarray, hi: np.ndarray) -> bool:
    """True when every polar state of the box is in K with KEEP_SLACK to spare."""
    sensor = scenario.sensor
    phi_abs_hi = max(abs(lo[2]), abs(hi[2]))
    phi_abs_lo = 0.0 if lo[2] <= 0.0 <= hi[2] else min(abs(lo[2]), abs(hi[2]))
    if phi_abs_hi > sensor.alpha - KEEP_SLACK:
        return False
    if scenario.include_collision and lo[0] < 2 * scenario.formation.r_0 + KEEP_SLACK:
        return False
    if lo[0] <= 0.0:
        return False
    # h2: rho cos(phi) <= D, worst at the largest rho and the smallest |phi|.
    return bool(hi[0] * math.cos(phi_abs_lo) <= sensor.front_distance - KEEP_SLACK)


@dataclass(frozen=True)
class TubeResult:
    """``verdict`` kept / lost / unknown, ``proved_until`` [s], the witness if lost."""

    verdict: str
    proved_until: float
    horizon: float
    reason: str
    witness: dict[str, Any] | None
    steps: int
    seconds: float
    #: Per start box of a box file (index, verdict, proved_until); empty for one box.
    start_boxes: tuple[dict[str, Any], ...] = ()

    def to_json(self) -> dict[str, Any]:
        extra = {"start_boxes": list(self.start_boxes)} if self.start_boxes else {}
        return {
            **extra,
            "verdict": self.verdict,
            "proved_until": self.proved_until,
            "horizon": self.horizon,
            "reason": self.reason,
            "witness": self.witness,
            "tube_steps": self.steps,
            "tube_step": TUBE_STEP,
            "timing": {"total": self.seconds},
        }


def tube(
    scenario: Scenario,
    centre: tuple[float, float, float],
    radius: float,
    horizon: float,
    *,
    step: float = TUBE_STEP,
    search: bool = True,
) -> TubeResult:
    """Prove K kept on [0, horizon] from the box, or say until when, and look for a loss."""
    points = [centre] + [
        tuple(c + d * radius for c, d in zip(centre, signs, strict=True))
        for signs in itertools.product((-1.0, 1.0), repeat=3)
    ]
    box = polar_box(centre, radius)
    return box_tube(scenario, box, points, horizon, step=step, search=search)  # type: ignore[arg-type]


def polar_start(
    lower: tuple[float, float, float], upper: tuple[float, float, float]
) -> tuple[tuple[np.ndarray, np.ndarray], list[tuple[float, float, float]]]:
    """A polar start box (rho, theta, phi) widened outward, and the Cartesian states of its
    centre and corners (the starts of the loss search)."""
    lo = np.array(lower, dtype=float) - START_WIDENING
    hi = np.array(upper, dtype=float) + START_WIDENING
    mid = 0.5 * (np.array(lower) + np.array(upper))
    polar = [tuple(mid), *itertools.product(*zip(lower, upper, strict=True))]
    points = []
    for rho, theta, phi in polar:
        x, y, beta = polar_to_cartesian(float(rho), float(theta), float(phi))
        points.append((float(x), float(y), float(beta)))
    return (lo, hi), points


def box_tube(
    scenario: Scenario,
    box: tuple[np.ndarray, np.ndarray] | None,
    points: list[tuple[float, float, float]],
    horizon: float,
    *,
    step: float = TUBE_STEP,
    search: bool = True,
) -> TubeResult:
    """The tube from a polar start box (None: no enclosure); ``points`` (the box's centre
    first, then corners, Cartesian) are where a loss is searched if the tube stops short."""
    start = time.perf_counter()
    if box is None:
        reason = "the start box contains L or straddles phi = +-pi"
        return _finish(scenario, points, horizon, 0.0, 0, start, search, reason)
    lo, hi = box
    if not box_in_k(scenario, lo, hi):
        return _finish(
            scenario, points, horizon, 0.0, 0, start, search, "the start box is not inside K"
        )
    program = polar_program(scenario.law.kind)
    u_lo, u_hi = scenario.leader.u_L_interval
    w = scenario.leader.w_LM
    inputs = [(u_lo, u_hi), (-w, w), *((p, p) for p in scenario_vector(scenario))]
    t, n = 0.0, 0
    reason = "kept on the whole horizon"
    while t < horizon:
        if n >= MAX_TUBE_STEPS or time.perf_counter() - start > MAX_TUBE_SECONDS:
            reason = "tube budget (steps or wall time) spent"
            break
        h = min(step, horizon - t)
        nxt = lift(program, lo, hi, h, inputs)
        if nxt is None:
            reason = f"no consistent tube step at t = {t:.4g} s"
            break
        new_lo, new_hi = nxt
        if not box_in_k(scenario, np.minimum(lo, new_lo), np.maximum(hi, new_hi)):
            reason = f"the tube reaches dK on the step after t = {t:.4g} s"
            break
        lo, hi, t, n = new_lo, new_hi, t + h, n + 1
    if t >= horizon:
        return TubeResult("kept", horizon, horizon, reason, None, n, time.perf_counter() - start)
    return _finish(scenario, points, horizon, t, n, start, search, reason)


def _finish(
    scenario: Scenario,
    points: list[tuple[float, float, float]],
    horizon: float,
    proved: float,
    steps: int,
    start: float,
    search: bool,
    reason: str,
) -> TubeResult:
    """Search the centre and the corners of the start box for a replayed loss before T."""
    if search:
        witness = _loss(scenario, points, horizon)
        if witness is not None:
            return TubeResult(
                "lost", proved, horizon, reason, witness, steps, time.perf_counter() - start
            )
    return TubeResult("unknown", proved, horizon, reason, None, steps, time.perf_counter() - start)


def _loss(
    scenario: Scenario, points: list[tuple[float, float, float]], horizon: float
) -> dict[str, Any] | None:
    from viscert.reachability.falsify import falsify
    from viscert.reachability.kernel import find_witness

    centre = points[0]
    found = find_witness(scenario, np.array(points, dtype=float), horizon=horizon)
    for witness in found:
        exit_time = None if witness is None else witness.replay.t_exit
        if witness is not None and exit_time is not None and exit_time <= horizon:
            return witness.to_json(trajectory=False)
    worst = falsify(scenario, centre, horizon=horizon)
    if worst.replay.leaves_K and worst.replay.t_exit is not None:
        return worst.to_json()
    return None


def boxes_tube(
    scenario: Scenario,
    starts: list[tuple[tuple[np.ndarray, np.ndarray] | None, list[tuple[float, float, float]]]],
    horizon: float,
    *,
    step: float = TUBE_STEP,
    search: bool = True,
) -> TubeResult:
    """The tube from every start box (box, search points): ``kept`` only if every box is
    kept; ``proved_until`` is the least over the boxes; a loss is searched from the box that
    stops first (one search, it is the costly part)."""
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    results: list[TubeResult] = []
    for index, (box, points) in enumerate(starts):
        if time.perf_counter() - start > MAX_BOXES_SECONDS:
            rows.append({"index": index, "verdict": "unknown", "proved_until": 0.0})
            continue
        result = box_tube(scenario, box, points, horizon, step=step, search=False)
        results.append(result)
        rows.append(
            {"index": index, "verdict": result.verdict, "proved_until": result.proved_until}
        )
    steps = sum(r.steps for r in results)
    proved = min(row["proved_until"] for row in rows)
    if all(row["verdict"] == "kept" for row in rows):
        reason = f"every one of the {len(rows)} start boxes is kept on the whole horizon"
        return TubeResult(
            "kept", horizon, horizon, reason, None, steps, time.perf_counter() - start, tuple(rows)
        )
    first = min(
        (row for row in rows if row["verdict"] != "kept"), key=lambda row: row["proved_until"]
    )
    index = first["index"]
    done = index < len(results)  # the boxes after the budget ran out were not run
    reason = f"start box {index}: " + (
        results[index].reason if done else f"not reached within {MAX_BOXES_SECONDS:g} s"
    )
    witness = _loss(scenario, starts[index][1], horizon) if search else None
    verdict = "lost" if witness is not None else "unknown"
    return TubeResult(
        verdict, proved, horizon, reason, witness, steps, time.perf_counter() - start, tuple(rows)
    )
