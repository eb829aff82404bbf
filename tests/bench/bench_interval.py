"""Benchmark of the interval branch and bound (wired into ``make bench`` by the lead).

Code generation (sympy -> interval programs, once per law) is timed apart from the
certificate itself, which is what the performance target is about.
"""

from __future__ import annotations

import time
from typing import Any

from viscert.invariance.branch_and_bound import bound_face
from viscert.invariance.margin_enclosure import face_programs
from viscert.models.numeric import face_models
from viscert.models.parameters import FollowerLaw, Gains, LawKind, Scenario, default_scenario

#: Repetitions of each timed certificate; the best is reported.
REPEATS = 3


def _scenarios() -> dict[str, Scenario]:
    base = default_scenario()
    tuned = Gains(k1=2.0, k2=0.8)
    return {
        "los default": base,
        "los k1=2 k2=0.8": Scenario(base.formation, base.leader, tuned, FollowerLaw(LawKind.LOS)),
        "los-measured default": Scenario(
            base.formation, base.leader, base.gains, FollowerLaw(LawKind.LOS_MEASURED)
        ),
        "los-measured k1=2 k2=0.8": Scenario(
            base.formation, base.leader, tuned, FollowerLaw(LawKind.LOS_MEASURED)
        ),
    }


def benchmark() -> dict[str, Any]:
    """Time the interval certificate of every face for a few scenarios.

    Return {scenario: {"codegen_s", "total_s", "faces": {name: {verdict, boxes, seconds}}}}.
    """
    out: dict[str, Any] = {}
    for label, scenario in _scenarios().items():
        start = time.perf_counter()
        models = face_models(scenario.law.kind, scenario.include_collision)
        for m in models:
            face_programs(m.split, m.free, scenario.leader.forward_only)
        codegen = time.perf_counter() - start
        best: dict[str, Any] | None = None
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            faces = {m.face.name: bound_face(m, scenario) for m in models}
            total = time.perf_counter() - t0
            if best is None or total < best["total_s"]:
                best = {
                    "total_s": total,
                    "faces": {
                        n: {"verdict": r.verdict.value, "boxes": r.boxes, "seconds": r.seconds}
                        for n, r in faces.items()
                    },
                }
        out[label] = {"codegen_s": codegen, **(best or {})}
    return out


if __name__ == "__main__":
    for name, result in benchmark().items():
        print(f"{name}: codegen {result['codegen_s']:.2f} s, certificate {result['total_s']:.3f} s")
        for face, r in result["faces"].items():
            print(f"    {face:24s} {r['verdict']:10s} {r['boxes']:6d} boxes {r['seconds']:.4f} s")
