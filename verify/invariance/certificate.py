"""Certificates: the verdict, how it was reached, and a deterministic JSON form.

Only :class:`Verdict` values leave the certifier. The JSON is byte-identical for the same
input: timings live under the ``timing`` key, which the ``digest`` does not cover.
"""

from __future__ import annotations

import enum
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

from viscert.models.parameters import Scenario

#: Layout version of the certificate JSON (and of the region and tune JSON of the CLI, which
#: embed or mirror it): an int, bumped when a key changes meaning. Readers reject others.
SCHEMA_VERSION = 1


class Verdict(enum.Enum):
    """The answer of a certificate; only a sound argument gives ``CERTIFIED``."""

    CERTIFIED = "certified"
    REFUTED = "refuted"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class Counterexample:
    """A boundary state and leader input with hdot_k > 0 STRICTLY (visibility is lost).

    ``hdot`` is the float64 value; ``hdot_lower`` > 0 is the arb-proved lower bound at the
    exact face point ``face_point`` (the face's free coordinates; ``q`` is its float image)
    under ``v_L`` (:mod:`viscert.invariance.refutation`). None: not proved (hand-made).
    """

    face: str
    constraint: str
    q: tuple[float, float, float]  # (x, y, beta)
    v_L: tuple[float, float]  # (u_L, w_L)
    hdot: float
    #: What a short closed-loop simulation from q under v_L showed (None: not run).
    simulation: dict[str, Any] | None = None
    hdot_lower: float | None = None
    hdot_upper: float | None = None
    face_point: tuple[tuple[str, float], ...] = ()
    proof: str = ""

    def to_json(self) -> dict[str, Any]:
        return {
            "face": self.face,
            "constraint": self.constraint,
            "q": list(self.q),
            "v_L": list(self.v_L),
            "hdot": self.hdot,
            "simulation": self.simulation,
            "hdot_lower": self.hdot_lower,
            "hdot_upper": self.hdot_upper,
            "face_point": dict(self.face_point),
            "proof": self.proof,
        }


@dataclass(frozen=True)
class FaceResult:
    """The outcome on one face of dK.

    ``margin`` is the proved upper bound of max hdot (interval method) or the largest
    sampled value (sampling); ``unresolved`` lists boxes left undecided with their bounds.
    """

    name: str
    constraint: str
    verdict: Verdict
    margin: float
    boxes: int
    seconds: float = 0.0
    unresolved: tuple[dict[str, Any], ...] = ()
    counterexample: Counterexample | None = None
    note: str = ""
    #: Not empty when a point with hdot = 0 (within arb precision) was found: the face is
    #: then UNKNOWN, never REFUTED, because (13) is sufficient, not necessary.
    touch: str = ""

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "constraint": self.constraint,
            "verdict": self.verdict.value,
            "margin": self.margin,
            "boxes": self.boxes,
            "unresolved": list(self.unresolved),
            "note": self.note,
        }
        if self.touch:
            out["touch"] = self.touch
        return out


@dataclass(frozen=True)
class Certificate:
    """Verdict, margin, method, arithmetic, per-face results, counterexample and inputs."""

    verdict: Verdict
    margin: float
    method: str
    arithmetic: str
    faces: tuple[FaceResult, ...]
    scenario: Scenario
    counterexample: Counterexample | None = None
    reason: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def body(self) -> dict[str, Any]:
        """The deterministic part of the JSON form (no timings)."""
        return {
            "schema_version": SCHEMA_VERSION,
            "verdict": self.verdict.value,
            "margin": self.margin,
            "method": self.method,
            "arithmetic": self.arithmetic,
            "reason": self.reason,
            "faces": [f.to_json() for f in self.faces],
            "counterexample": None
            if self.counterexample is None
            else self.counterexample.to_json(),
            "inputs": scenario_json(self.scenario),
            "time_model": self.scenario.time.to_json(),
            "version": package_version(),
            **self.extra,
        }

    def digest(self) -> str:
        text = json.dumps(finite_json(self.body()), sort_keys=True, separators=(",", ":"))
        return "sha256:" + hashlib.sha256(text.encode()).hexdigest()

    def to_json(self) -> dict[str, Any]:
        out = finite_json(self.body())
        out["digest"] = self.digest()
        out["timing"] = {f.name: f.seconds for f in self.faces}
        return out

    def dumps(self) -> str:
        return json.dumps(self.to_json(), sort_keys=True, indent=2, allow_nan=False)


def finite_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None: strict JSON has no Infinity.

    An infinite margin means "no finite bound was proved" (singular boxes); the face's
    ``unresolved`` list says where.
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_json(v) for v in value]
    return value


def scenario_json(scenario: Scenario) -> dict[str, Any]:
    """Every input of a certificate, by model name (the field table of the parameters), and
    the footprint's vertices [[x, y], ...] when K is a footprint (alpha and L_s then unused)."""
    out = scenario.to_dict()
    if scenario.footprint is not None:
        out["footprint"] = scenario.footprint.to_json()
    return out


def package_version() -> str:
    from importlib import metadata  # ~30 ms: only when a JSON is written, not at start-up

    try:
        return metadata.version("viscert")
    except metadata.PackageNotFoundError:  # running from a source tree without install
        return "0+unknown"
