"""``make bench``: every benchmark in one run, with baselines measured in the same run.

Machines are noisy, so the figures that matter are ratios against a baseline timed here:
- interval certificate vs. the sampling falsifier on the same scenario (issue 3);
- the certified gain region (CEGIS) vs. a naive grid of certificates over the same box
  (issue 4), and the tuning time with its number of CEGIS rounds;
- the proved leader and follower-offset tubes vs. one replay of the mission (issue 6);
- the generated interval kernels vs. the op-by-op interpreter, and whole ``viscert`` processes
  with a warm derivation cache vs. none (issue 13, bench_kernel.py).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import TypeVar

import numpy as np
from bench_interval import benchmark as interval_benchmark
from bench_sampling import benchmark as sampling_benchmark
from viscert.invariance.certificate import Verdict
from viscert.invariance.certify import certify
from viscert.models.parameters import FollowerLaw, Gains, LawKind, default_scenario

T = TypeVar("T")

#: Side of the naive grid of certificates the gain region is compared with.
NAIVE_GRID = 8


def _timed(fn: Callable[[], T]) -> tuple[T, float]:
    start = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - start


def region_vs_grid() -> dict[str, float]:
    """Seconds for gain_region vs. NAIVE_GRID^2 interval certificates over the same box."""
    from viscert.gains.region import DEFAULT_K1_MAX, DEFAULT_K2_MAX, gain_region

    base = default_scenario()
    certify(base, method="interval")  # generate the code before timing
    region, region_s = _timed(lambda: gain_region(base, k2=2.0))
    grid = [
        (k1, k2)
        for k1 in np.linspace(DEFAULT_K1_MAX / NAIVE_GRID, DEFAULT_K1_MAX, NAIVE_GRID)
        for k2 in np.linspace(DEFAULT_K2_MAX / NAIVE_GRID, DEFAULT_K2_MAX, NAIVE_GRID)
    ]

    def naive() -> int:
        return sum(
            certify(
                dataclasses.replace(base, gains=Gains(float(a), float(b))), method="interval"
            ).verdict
            is Verdict.CERTIFIED
            for a, b in grid
        )

    certified, naive_s = _timed(naive)
    return {
        "region_s": region_s,
        "region_certifications": region.rounds,
        "naive_grid_s": naive_s,
        "naive_grid_certifications": len(grid),
        "naive_grid_certified": certified,
        "ratio_region_over_naive": region_s / naive_s,
    }


def tuning() -> dict[str, float]:
    from viscert.gains.tuning import tune

    base = default_scenario()
    result, seconds = _timed(lambda: tune(base, u_FM=3.0, w_FM=3.0))
    return {"tune_s": seconds, "rounds": result.rounds, "k1": result.k1, "k2": result.k2}


def main() -> None:
    print("== interval branch and bound (after code generation) ==")
    intervals = interval_benchmark()
    for name, result in intervals.items():
        boxes = sum(r["boxes"] for r in result["faces"].values())
        print(f"  {name:28s} certificate {result['total_s']:.3f} s, {boxes} boxes")
    print("== sampling falsifier ==")
    sampling = sampling_benchmark()
    for law, parts in sampling.items():
        for part, figures in parts.items():
            for key, value in figures.items():
                print(f"  {law:6} {part:8} {key:18} {value:14.4g}")
    los = intervals["los default"]["total_s"]
    start = time.perf_counter()
    certify(default_scenario(), method="sampling")
    falsify_s = time.perf_counter() - start
    print(f"  ratio interval certificate / sampling pass (los default): {los / falsify_s:.2f}")
    fixed = dataclasses.replace(default_scenario(), law=FollowerLaw(LawKind.FIXED, 0.2))
    certify(fixed, method="interval")
    start = time.perf_counter()
    verdict = certify(fixed, method="interval").verdict.value
    print(f"  fixed law interval verdict {verdict} in {time.perf_counter() - start:.3f} s")
    print("== gain region vs naive grid of certificates ==")
    for key, value in region_vs_grid().items():
        print(f"  {key:28s} {value:.4g}")
    print("== tuning (u_FM = 3, w_FM = 3) ==")
    for key, value in tuning().items():
        print(f"  {key:28s} {value:.4g}")
    print("== mission proofs next to one replay of the built-in corridor ==")
    from bench_mission import benchmark as mission_benchmark

    for key, value in mission_benchmark().items():
        print(f"  {key:32s} {value:.4g}")
    print("== SOS (one SDP + exact check) next to the interval method, same questions ==")
    from bench_sos import benchmark as sos_benchmark
    from bench_sos import report_lines

    for line in report_lines(sos_benchmark()):
        print("  " + line)
    print("== start-up and interval kernel (issue 13): kernels vs interpreter, cache vs none ==")
    from bench_kernel import interval_figures, process_figures
    from bench_kernel import report_lines as kernel_lines

    for line in kernel_lines(interval_figures(), process_figures()):
        print("  " + line)
    print("== sampled control (issue 11): certificate, max_sample_period, simulated loss ==")
    from bench_sampled import benchmark as sampled_benchmark

    for key, value in sampled_benchmark().items():
        print(f"  {key}: {value}")
    print("== viscert sweep: points/s on 1 and 2 local Dask workers, vs certify processes ==")
    from bench_sweep import benchmark as sweep_benchmark

    for key, value in sweep_benchmark().items():
        print(f"  {key:32s} {value:.4g}")


if __name__ == "__main__":
    main()
