"""Benchmark of the sampling falsifier: boundary points per second for the LOS and fixed laws.

Two numbers per law: the dense grid kernel alone (:func:`viscert.invariance.sampling.grid_maximum`
on
a large tensor grid of each 2-D face) and the whole falsifier
(:func:`viscert.invariance.sampling.falsify`
at its default grid, refinement and probes included). Face models are generated before the
clock starts; each figure is the best of a few repeats, so it measures the kernel, not sympy.
"""

from __future__ import annotations

import dataclasses
import math
import time

from viscert.invariance.sampling import DEFAULT_GRID, face_axes, falsify, grid_maximum
from viscert.models.numeric import face_models
from viscert.models.parameters import FollowerLaw, LawKind, Scenario, default_scenario

#: Points per coordinate of the kernel benchmark grid (BENCH_GRID**2 points per face).
BENCH_GRID = 2048
#: Repeats per measurement; the best time is kept.
REPEATS = 3
#: The fixed law's direction in the benchmark [rad]: a bearing offset, as in the tests.
FIXED_GAMMA = math.radians(20.0)


def _best_time(run: object, repeats: int = REPEATS) -> float:
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        run()  # type: ignore[operator]
        best = min(best, time.perf_counter() - start)
    return best


def kernel_rate(scenario: Scenario, grid: int = BENCH_GRID) -> dict[str, float]:
    """Points per second of the grid kernel on each 2-D face, and over all of them."""
    rates: dict[str, float] = {}
    total_points, total_time = 0, 0.0
    for model in face_models(scenario.law.kind, scenario.include_collision):
        bounds = model.bounds(scenario)
        if len(bounds) != 2:
            continue
        axes = face_axes(bounds, grid)
        seconds = _best_time(lambda m=model, a=axes: grid_maximum(m, scenario, a))
        points = grid * grid
        rates[model.face.name] = points / seconds
        total_points += points
        total_time += seconds
    rates["all 2-D faces"] = total_points / total_time
    return rates


def falsifier_rate(scenario: Scenario, grid: int = DEFAULT_GRID) -> dict[str, float]:
    """Points per second and seconds of one full :func:`falsify` run."""
    samples = falsify(scenario, grid=grid)
    seconds = _best_time(lambda: falsify(scenario, grid=grid))
    points = sum(s.points for s in samples)
    return {"points": float(points), "seconds": seconds, "points_per_second": points / seconds}


def benchmark() -> dict[str, dict[str, dict[str, float]]]:
    """{law: {"kernel": per-face points/s, "falsify": whole-run figures}} for LOS and fixed."""
    base = default_scenario()
    laws = {
        "los": FollowerLaw(LawKind.LOS),
        "fixed": FollowerLaw(LawKind.FIXED, FIXED_GAMMA),
    }
    out: dict[str, dict[str, dict[str, float]]] = {}
    for name, law in laws.items():
        scenario = dataclasses.replace(base, law=law)
        face_models(law.kind, scenario.include_collision)  # generate before timing
        out[name] = {"kernel": kernel_rate(scenario), "falsify": falsifier_rate(scenario)}
    return out


if __name__ == "__main__":
    for law, parts in benchmark().items():
        for part, figures in parts.items():
            for key, value in figures.items():
                print(f"{law:6} {part:8} {key:16} {value:14.4g}")
