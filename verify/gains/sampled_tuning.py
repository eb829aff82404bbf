"""Gains for a sampled follower: the continuous-time tuning, then a search of sampled proofs.

The safe gain set of the sampled-data certificate is not convex (larger gains mean faster
motion, so a larger reach-back set), so the CEGIS program of :mod:`viscert.gains.tuning`
cannot be reused as it is. Instead:

1. tune the continuous-time loop (time model zero): the CT-safe set contains the sampled-safe
   set (the sampled command set contains the CT command), so its cuts are necessary;
2. certify with the sampled-data argument the CT optimum, then candidates on a grid of the
   gains the CT cuts allow (nearest to the CT optimum first) until one is certified;
3. prove the actuator limits for it (:func:`prove_sampled_actuator_limits`): without noise
   every command is the law at a state of K, so the CT proof over K covers it; with noise
   the proof runs over the box of measured states (K inflated by the noise). The ultimate
   set is a continuous-time notion and is not certified for a sampled loop (None).

Every gain pair reported as certified is so by a sampled-data certificate.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from viscert.gains.polygon import contains
from viscert.gains.tuning import TuneResult, footprint_rho_lo, prove_actuator_limits, tune
from viscert.invariance.certificate import FaceResult, Verdict
from viscert.models.parameters import Gains, Scenario, TimeModel

if TYPE_CHECKING:
    from viscert.models.visibility import Face

#: Side of the grid of candidate gains over the CT-allowed polygon.
CANDIDATE_GRID = 7
#: Sampled certificates tried at most.
MAX_CANDIDATES = 24


def tune_sampled(
    scenario: Scenario,
    *,
    k1_max: float,
    k2_max: float,
    u_FM: float | None = None,
    w_FM: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> TuneResult:
    """Gains certified by the sampled-data argument for ``scenario``'s time model (see above).

    Returns the last candidate tried, with its (then not certified) certificate, when none is.
    """
    from viscert.invariance.certify import certify

    say = progress or (lambda _msg: None)
    ct_scenario = dataclasses.replace(scenario, time=TimeModel())
    ct = tune(
        ct_scenario,
        k1_max=k1_max,
        k2_max=k2_max,
        u_FM=u_FM,
        w_FM=w_FM,
        progress=say,
        finish=False,  # the actuator limits are proved below; no ultimate set when sampled
    )
    tried = 0
    cert = None
    gains = (ct.k1, ct.k2)
    for gains in _candidates(ct, (k1_max, k2_max)):
        tried += 1
        say(f"sampled certificate {tried}: k1 = {gains[0]:.6g}, k2 = {gains[1]:.6g}")
        candidate = dataclasses.replace(scenario, gains=Gains(*gains))
        cert = certify(candidate, method="interval")
        if cert.verdict is Verdict.CERTIFIED or tried >= MAX_CANDIDATES:
            break
    if cert is None:  # no candidate at all: the CT optimum was the only one
        cert = certify(dataclasses.replace(scenario, gains=Gains(*gains)), method="interval")
    chosen = dataclasses.replace(scenario, gains=Gains(*gains))
    actuators = _actuators(chosen, u_FM, w_FM, say)
    return dataclasses.replace(
        ct,
        k1=gains[0],
        k2=gains[1],
        margin=cert.margin,
        certificate=cert,
        ultimate=None,
        actuators=actuators,
        rounds=ct.rounds + tried,
        constraints=(
            *ct.constraints,
            "sampled-data certificate (viscert.invariance.sampled_data) of the chosen gains",
        ),
    )


def _candidates(ct: TuneResult, box: tuple[float, float]) -> list[tuple[float, float]]:
    """The CT optimum, then grid points inside every CT-allowed polygon, nearest first."""
    polygons = [np.asarray(p, dtype=np.float64) for _, p in ct.allowed if len(p) >= 3]
    k1s = np.linspace(box[0] / CANDIDATE_GRID, box[0], CANDIDATE_GRID)
    k2s = np.linspace(box[1] / CANDIDATE_GRID, box[1], CANDIDATE_GRID)
    inside = [
        (float(a), float(b))
        for a in k1s
        for b in k2s
        if all(contains(p, np.array([a, b])) for p in polygons)
    ]
    inside.sort(key=lambda g: (math.hypot(g[0] - ct.k1, g[1] - ct.k2), g))
    return [(ct.k1, ct.k2), *inside]


def _actuators(
    scenario: Scenario,
    u_FM: float | None,
    w_FM: float | None,
    say: Callable[[str], None],
) -> tuple[FaceResult, ...]:
    return prove_sampled_actuator_limits(scenario, u_FM, w_FM, progress=say)


def prove_sampled_actuator_limits(
    scenario: Scenario,
    u_FM: float | None,
    w_FM: float | None,
    *,
    progress: Callable[[str], None] | None = None,
) -> tuple[FaceResult, ...]:
    """+-u_F <= u_FM and +-w_F <= w_FM for every command the sampled follower can hold.

    Every held command is the law at a *measured* state: a state of K (the reach-back argument
    of :mod:`viscert.invariance.sampled_data` only uses states of K) plus an error in the noise
    box, with the leader input of the sample in its box. Without noise that is the law over
    K, the continuous-time proof (:func:`viscert.gains.tuning.prove_actuator_limits`). With
    noise the same interval branch and bound runs over the box of measured states
    :func:`viscert.models.actuation.measured_region` (K inflated by the noise, enclosed in a
    box). A point of that box above the limit need not be a measured state of K (the box
    holds more), so a refutation there is reported UNKNOWN, never REFUTED.
    """
    t = scenario.time
    if t.range_noise == 0.0 and t.bearing_noise == 0.0:
        return prove_actuator_limits(scenario, u_FM, w_FM, progress=progress)
    from viscert.invariance.branch_and_bound import bound_face
    from viscert.models.actuation import measured_limit_split, measured_region
    from viscert.models.numeric import split_model

    say = progress or (lambda _msg: None)
    if scenario.footprint is None:
        region = measured_region(
            t.range_noise, t.bearing_noise, include_collision=scenario.include_collision
        )
    else:
        region = _inflated_footprint_box(scenario)
    out = []
    for which, limit in (("u_F", u_FM), ("w_F", w_FM)):
        if limit is None:
            continue
        for sign in (1, -1):
            say(f"proving |{which}| <= {limit:g} at every measured state (noise)")
            name = f"{'+' if sign > 0 else '-'}{which} <= {limit:g} (measured)"
            split = measured_limit_split(scenario.law.kind, which, sign, limit)
            model = split_model(dataclasses.replace(region, name=name), split)
            quantity = f"{'+' if sign > 0 else '-'}{which} - {limit:g}"
            why = "the limit is met with equality, not exceeded"
            result = bound_face(model, scenario, quantity=quantity, why=why)
            if result.verdict is Verdict.REFUTED:
                note = (
                    "a point of the box of measured states exceeds the limit; the box holds "
                    f"more than K inflated by the noise, so this is no refutation ({result.note})"
                )
                result = dataclasses.replace(
                    result, verdict=Verdict.UNKNOWN, counterexample=None, note=note
                )
            out.append(result)
    return tuple(out)


def _inflated_footprint_box(scenario: Scenario) -> Face:
    """The footprint's polar box (a superset of its K) widened by the noise box: every
    measured state of a state of K lies in it (the range and bearing errors enter as exact
    rationals of the given floats)."""
    import sympy as sp
    from viscert.models import symbols as s
    from viscert.models.footprint_faces import polar_box

    assert scenario.footprint is not None
    box = polar_box(scenario.footprint, footprint_rho_lo(scenario))
    widen = {
        s.rho: sp.Rational(scenario.time.range_noise),
        s.phi: sp.Rational(scenario.time.bearing_noise),
    }
    free = tuple((sym, lo - widen.get(sym, 0), hi + widen.get(sym, 0)) for sym, lo, hi in box.free)
    return dataclasses.replace(box, name="K + noise", free=free)
