"""Benchmark of ``viscert reach`` on the two targets of issue 12 (run by hand, not collected).

    .venv/bin/python tests/bench/bench_reach.py

For each target: wall time of the inner estimate and of the outer (Monte Carlo) estimate,
the inner fraction (sound lower bound), the outer fraction (seeded Monte Carlo, with its 95 %
interval) and the gap 1 - inner - outer. The hj_reachability peer runs in its own
environment: tests/bench/bench_reach_hj.py.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time

from viscert.models.parameters import (
    FollowerLaw,
    Formation,
    Gains,
    LawKind,
    LeaderBounds,
    Scenario,
    Sensor,
    default_scenario,
)
from viscert.reachability.kernel import inner_estimate, outer_estimate


def targets() -> dict[str, Scenario]:
    formation = Scenario(
        Formation(0.25, 2.0, Sensor(math.radians(30.0), 5.0)),
        LeaderBounds(1.0, 0.5),
        Gains(1.5, 2.0),
        FollowerLaw(LawKind.LOS),
    )
    return {
        "default scenario, fixed law": dataclasses.replace(
            default_scenario(), law=FollowerLaw(LawKind.FIXED)
        ),
        "formation k1 = 1.5 (under-tuned)": formation,
        "formation k1 = 3 (certified)": dataclasses.replace(formation, gains=Gains(3.0, 2.0)),
    }


def main() -> None:
    rows = {}
    for name, scenario in targets().items():
        start = time.perf_counter()
        inner = inner_estimate(scenario)
        outer = outer_estimate(scenario, inner)
        total = time.perf_counter() - start
        rows[name] = {
            "seconds": round(total, 2),
            "inner_seconds": round(inner.seconds, 2),
            "outer_seconds": round(outer.seconds, 2),
            "inner_fraction": round(inner.fraction, 5),
            "outer_fraction": round(outer.fraction, 5),
            "outer_interval_95": [round(v, 5) for v in outer.interval],
            "gap": round(max(0.0, 1.0 - inner.fraction - outer.fraction), 5),
            "members": len(inner.members),
        }
        print(name, json.dumps(rows[name]), flush=True)


if __name__ == "__main__":
    main()
