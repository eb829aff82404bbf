"""The largest certified sample period (or bearing-noise bound): a search of proofs.

``largest_certified(scenario, field)`` bisects one field of the time model
(``sample_period`` [s] or ``bearing_noise`` [rad]) with the others fixed. Every step is a full
sampled-data certificate (:mod:`viscert.invariance.sampled_data`, interval method), so the
reported value is *certified*; it is the largest certified value the bisection met, not a
proof that larger values fail (the argument is conservative, and an unknown is not a
refutation). The certificate at the reported value comes with it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from viscert.invariance.certificate import Certificate, Verdict
from viscert.invariance.certify import DEFAULT_MAX_BOXES, certify
from viscert.models.errors import ParameterError
from viscert.models.parameters import DEG, FIELDS, Scenario, TimeModel

#: The fields that can be searched, with the first trial value (model units).
SEARCHABLE: dict[str, float] = {"sample_period": 1e-3, "bearing_noise": 0.25 * DEG}
#: Bisection steps at most after the bracket is found (the bracket shrinks 2^-STEPS).
STEPS = 12
#: The bisection stops once the bracket is this narrow relative to its upper end.
REL_TOL = 0.01
#: Doublings of the first trial value at most while looking for a failing value.
MAX_DOUBLINGS = 40


@dataclass(frozen=True)
class SearchResult:
    """The largest certified value (None: not even 0), its certificate and every step."""

    field: str
    value: float | None
    failed_above: float | None
    certificate: Certificate
    steps: tuple[tuple[float, str], ...]

    def to_json(self) -> dict[str, Any]:
        scale = DEG if self.field == "bearing_noise" else 1.0
        return {
            "field": FIELDS[self.field].key,
            "largest_certified": None if self.value is None else self.value / scale,
            "smallest_not_certified": None
            if self.failed_above is None
            else self.failed_above / scale,
            "steps": [{"value": v / scale, "verdict": verdict} for v, verdict in self.steps],
            "note": "each step is a sampled-data certificate; the value is the largest one "
            "certified by the bisection, not a proof that larger values fail",
        }


def _with(scenario: Scenario, field: str, value: float) -> Scenario:
    time = dataclasses.replace(scenario.time, **{field: value})
    return dataclasses.replace(scenario, time=TimeModel(**dataclasses.asdict(time)))


def largest_certified(
    scenario: Scenario,
    field: str,
    *,
    max_boxes: int = DEFAULT_MAX_BOXES,
    steps: int = STEPS,
    progress: Any = None,
) -> SearchResult:
    """Bisect ``field`` of the time model for the largest certified value (see module doc)."""
    if field not in SEARCHABLE:
        raise ParameterError("field", field, "one of " + ", ".join(SEARCHABLE))
    high_limit = FIELDS[field].high * FIELDS[field].scale  # type: ignore[operator]
    if field == "bearing_noise":
        high_limit = min(high_limit, scenario.sensor.alpha)
    log: list[tuple[float, str]] = []

    def proof(value: float) -> Certificate:
        cert = certify(_with(scenario, field, value), method="interval", max_boxes=max_boxes)
        log.append((value, cert.verdict.value))
        if progress is not None:
            progress(f"{field} {value:.6g}: {cert.verdict.value}", len(log))
        return cert

    base = proof(0.0)
    if base.verdict is not Verdict.CERTIFIED:
        return SearchResult(field, None, 0.0, base, tuple(log))
    lo, lo_cert, hi = 0.0, base, None
    trial = SEARCHABLE[field]
    for _ in range(MAX_DOUBLINGS):
        trial = min(trial, high_limit)
        cert = proof(trial)
        if cert.verdict is not Verdict.CERTIFIED:
            hi = trial
            break
        lo, lo_cert = trial, cert
        if trial >= high_limit:
            break
        trial *= 2.0
    if hi is None:
        return SearchResult(field, lo, None, lo_cert, tuple(log))
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi or hi - lo <= REL_TOL * hi:
            break
        cert = proof(mid)
        if cert.verdict is Verdict.CERTIFIED:
            lo, lo_cert = mid, cert
        else:
            hi = mid
    if not math.isfinite(lo):
        raise ValueError(f"{field}: got {lo}, expected a finite certified value")
    return SearchResult(field, lo, hi, lo_cert, tuple(log))
