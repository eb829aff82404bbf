"""Strengthen an undecided certificate: a leader trajectory that leaves K from a touch point.

When the worst CONSTANT leader input only touches dK (hdot = 0 within arb precision at a face
point, so the certificate is UNKNOWN, see :mod:`viscert.invariance.refutation`), a
time-varying leader may still drive the state out. From every touch point this module
replays the constant worst input over a longer horizon and runs the optimal-control
falsifier (:func:`viscert.reachability.falsify.falsify`); every candidate is REPLAYED with
the exact law (:func:`viscert.reachability.replay.replay`) before it is reported.

What such a ``trajectory_witness`` proves is stated in it: a float (DOP853) replay of the
exact closed loop under an admissible leader signal passes max h_k > EXIT_MARGIN. That is
strong numerical evidence that K is not invariant, NOT a proof: the verdict stays UNKNOWN
("refuted" means hdot > 0 strictly proved at a boundary point, nothing else).

The import direction is kept: reachability imports invariance, never the reverse; the
certify command (``viscert.cli.certify``) calls :func:`trajectory_witness`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np
from viscert.invariance.certificate import Certificate, Verdict
from viscert.invariance.sampling import model_for
from viscert.models.numeric import polar_to_cartesian
from viscert.models.parameters import Scenario
from viscert.reachability.replay import EXIT_MARGIN, LeaderSignal, Replay, constant_signal, replay

#: Horizon [s] of the constant-input replay and of the falsifier from a touch point (the
#: falsifier costs ~10 s per point at this size: certify must stay interactive).
STRENGTHEN_HORIZON = 1.0
#: Piecewise-constant intervals of the falsifier's leader signal.
STRENGTHEN_INTERVALS = 10
#: Distinct touch points searched (in face order).
MAX_TOUCH_POINTS = 2
#: Budget of the constant-input replay: right-hand-side evaluations only, no wall-time cut
#: (the JSON must not depend on the machine's load).
REPLAY_EVALUATIONS = 20_000
REPLAY_SECONDS = 600.0
#: What a witness proves, in the words the JSON carries.
PROVES = (
    "a float replay (scipy DOP853, exact law, admissible leader signal) passes max h_k > "
    f"EXIT_MARGIN = {EXIT_MARGIN:g}: numerical evidence that K is not invariant, not a proof; "
    "the verdict stays unknown"
)
#: The touch note of :func:`viscert.invariance.refutation.touch_reason` (quantity hdot).
_TOUCH = re.compile(r"hdot = 0 within arb precision at (\S+) \(([^)]*)\), v_L = \[([^\]]*)\]")


@dataclass(frozen=True)
class TouchPoint:
    """A face point where hdot = 0 within arb precision, and its worst constant input."""

    face: str
    free: tuple[tuple[str, float], ...]
    q: tuple[float, float, float]
    v_L: tuple[float, float]


def touch_points(scenario: Scenario, cert: Certificate) -> list[TouchPoint]:
    """The touch points named in ``cert``'s face results (at most MAX_TOUCH_POINTS)."""
    out: list[TouchPoint] = []
    for face in cert.faces:
        match = _TOUCH.search(face.touch) if face.touch else None
        if match is None or len(out) >= MAX_TOUCH_POINTS:
            continue
        name, coords, inputs = match.groups()
        free = tuple(
            (key.strip(), float(value))
            for key, value in (pair.split("=") for pair in coords.split(","))
        )
        model = model_for(scenario, name)
        if [key for key, _ in free] != [str(v) for v in model.free]:
            continue  # a note about other coordinates: not a face point of this model
        state = model.point(np.array([v for _, v in free], dtype=float), scenario)
        x, y, beta = polar_to_cartesian(state["rho"], state["theta"], state["phi"])
        u_L, w_L = (float(v) for v in inputs.split(","))
        q = (float(x), float(y), float(beta))
        if all(p.q != q for p in out):  # a corner repeats its side face's point
            out.append(TouchPoint(name, free, q, (u_L, w_L)))
    return out


def _witness(point: TouchPoint, source: str, signal: LeaderSignal, run: Replay) -> dict[str, Any]:
    return {
        "face": point.face,
        "face_point": dict(point.free),
        "q0": list(point.q),
        "source": source,
        "leader": signal.to_json(),
        "replay": run.to_json(trajectory=False),
        "proves": PROVES,
    }


def trajectory_witness(
    scenario: Scenario,
    cert: Certificate,
    *,
    horizon: float | None = None,
    intervals: int | None = None,
) -> dict[str, Any] | None:
    """``{"witness", "searched"}`` for an UNKNOWN certificate with touch points, else None.

    ``witness`` is the first replayed exit found (the constant worst input first, then the
    falsifier), or None; ``searched`` lists what was tried from each touch point.
    """
    from viscert.reachability.falsify import falsify

    horizon = STRENGTHEN_HORIZON if horizon is None else horizon
    intervals = STRENGTHEN_INTERVALS if intervals is None else intervals
    if cert.verdict is not Verdict.UNKNOWN:
        return None
    points = touch_points(scenario, cert)
    if not points:
        return None
    searched: list[dict[str, Any]] = []
    for point in points:
        signal = constant_signal(*point.v_L, horizon)
        held = replay(
            scenario,
            point.q,
            signal,
            max_evaluations=REPLAY_EVALUATIONS,
            max_seconds=REPLAY_SECONDS,
        )
        entry: dict[str, Any] = {
            "face": point.face,
            "q0": list(point.q),
            "constant_input": {"v_L": list(point.v_L), "max_h": held.max_h, "status": held.status},
        }
        searched.append(entry)
        if held.leaves_K:
            return {
                "witness": _witness(point, "constant worst input", signal, held),
                "searched": searched,
            }
        worst = falsify(scenario, point.q, horizon=horizon, intervals=intervals)
        entry["falsifier"] = {"max_h": worst.replay.max_h, "status": worst.replay.status}
        if worst.replay.leaves_K:
            return {
                "witness": _witness(
                    point, "falsifier (CasADi + IPOPT)", worst.signal, worst.replay
                ),
                "searched": searched,
            }
    return {"witness": None, "searched": searched}
