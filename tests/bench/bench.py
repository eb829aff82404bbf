"""``make bench``: every benchmark in one run, with baselines measured in the same run.

Machines are noisy, so the figures that matter are ratios against a baseline timed here:
- interval certificate vs. the sampling falsifier on the same scenario (issue 3);
- the certified gain region (CEGIS) vs. a naive grid of certificates over the same box
  (issue 4), and the tuning time with its number of CEGIS rounds;
- the proved leader and follower-offset tubes vs. one replay of the mission (issue 6), and
  ``viscert tune --map`` cold and warm vs. a warm ``viscert certify`` (bench_tune_map.py);
- the generated interval kernels vs. the op-by-op interpreter, and whole ``viscert`` processes
  with a warm derivation cache vs. none (issue 13, bench_kernel.py);
- sampled control, ``viscert chain``, the reachability estimates, random ``--no-collision``
  certificates, ``viscert sweep`` on 1 and 2 workers, and the hj_reachability peer when it is
  installed.

Every section runs in its own process (``python bench.py --section NAME``) under a wall-time
budget (:data:`SECTIONS`, in all under 12 minutes): a section over its budget is stopped and
says so, and the next one runs. The derivation cache on disk carries the generated code from
one section to the next. ``python bench.py NAME ...`` runs only the named sections.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import subprocess
import sys
import time
from collections.abc import Callable
from typing import TypeVar

import numpy as np
from bench_interval import DEFAULT_ROW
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


def section_warm_up() -> None:
    """Derive every law once (a fresh machine's derivation cache), so that the sections after
    it time their work, not the first run's code generation."""
    print("== warm-up: one certificate per law (fills the derivation cache) ==")
    for kind in LawKind:
        scenario = dataclasses.replace(default_scenario(), law=FollowerLaw(kind))
        start = time.perf_counter()
        verdict = certify(scenario, method="interval").verdict.value
        print(f"  {kind.value:14s} {verdict:10s} {time.perf_counter() - start:.1f} s", flush=True)


def section_intervals() -> None:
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
    los = intervals[DEFAULT_ROW]["total_s"]
    start = time.perf_counter()
    certify(default_scenario(), method="sampling")
    falsify_s = time.perf_counter() - start
    print(f"  ratio interval certificate / sampling pass ({DEFAULT_ROW}): {los / falsify_s:.2f}")
    fixed = dataclasses.replace(default_scenario(), law=FollowerLaw(LawKind.FIXED, 0.2))
    certify(fixed, method="interval")
    start = time.perf_counter()
    verdict = certify(fixed, method="interval").verdict.value
    print(f"  fixed law interval verdict {verdict} in {time.perf_counter() - start:.3f} s")


def section_gains() -> None:
    print("== gain region vs naive grid of certificates ==")
    for key, value in region_vs_grid().items():
        print(f"  {key:28s} {value:.4g}")
    print("== tuning (u_FM = 3, w_FM = 3) ==")
    for key, value in tuning().items():
        print(f"  {key:28s} {value:.4g}")


def section_mission() -> None:
    print("== mission proofs next to one replay of the built-in corridor ==")
    from bench_mission import benchmark as mission_benchmark

    for key, value in mission_benchmark().items():
        print(f"  {key:32s} {value:.4g}")


def section_tune_map() -> None:
    print("== viscert tune --map (issue 13: the main job), cold and warm, vs a warm certify ==")
    from bench_tune_map import benchmark as tune_map_benchmark
    from bench_tune_map import report_lines as tune_map_lines

    for line in tune_map_lines(tune_map_benchmark()):
        print("  " + line)


def section_sos() -> None:
    print("== SOS (one SDP + exact check) next to the interval method, same questions ==")
    from bench_sos import benchmark as sos_benchmark
    from bench_sos import report_lines

    for line in report_lines(sos_benchmark()):
        print("  " + line)


def section_kernel() -> None:
    print("== start-up and interval kernel (issue 13): kernels vs interpreter, cache vs none ==")
    from bench_kernel import interval_figures, process_figures
    from bench_kernel import report_lines as kernel_lines

    for line in kernel_lines(interval_figures(), process_figures()):
        print("  " + line)


def section_sampled() -> None:
    print("== sampled control (issue 11): certificate, max_sample_period, simulated loss ==")
    from bench_sampled import benchmark as sampled_benchmark

    for key, value in sampled_benchmark().items():
        print(f"  {key}: {value}")


def section_chain() -> None:
    print("== viscert chain (issue 14): chains next to one two-robot certificate ==")
    from bench_chain import benchmark as chain_benchmark

    for key, value in chain_benchmark().items():
        print(f"  {key:32s} {value:.4g}")


def section_reach() -> None:
    print("== reachability (issue 12): inner (proof) and outer (witness) estimates ==")
    from bench_reach import main as reach_main

    reach_main()


def section_no_collision() -> None:
    print(f"== {NO_COLLISION_COUNT} random --no-collision certificates (issue 16) ==")
    from bench_no_collision import main as no_collision_main

    no_collision_main(NO_COLLISION_COUNT)


def section_sweep() -> None:
    print("== viscert sweep: points/s on 1 and 2 local Dask workers, vs certify processes ==")
    from bench_sweep import benchmark as sweep_benchmark

    for key, value in sweep_benchmark().items():
        print(f"  {key:32s} {value:.4g}")


def section_hj() -> None:
    print("== hj_reachability peer (issue 12; a grid method, not a proof) ==")
    if importlib.util.find_spec("hj_reachability") is None:
        print("  hj-reachability is not installed in this environment (see bench_reach_hj.py)")
        return
    from bench_reach_hj import run as hj_run

    for gain in (1.5, 3.0):
        print(f"  {hj_run(gain, HJ_GRID, HJ_HORIZON)}")


#: Random scenarios of the no-collision section (bench_no_collision.py runs 1,000 alone).
NO_COLLISION_COUNT = 100
#: Grid points per axis and horizon [s] of the hj_reachability section.
HJ_GRID, HJ_HORIZON = 31, 2.0

#: Each section: its function and its wall-time budget [s] (idle 2-core machine, with slack;
#: the budgets add up to under 12 minutes).
SECTIONS: dict[str, tuple[Callable[[], None], float]] = {
    "warm-up": (section_warm_up, 60.0),
    "intervals": (section_intervals, 30.0),
    "gains": (section_gains, 35.0),
    "mission": (section_mission, 35.0),
    "tune-map": (section_tune_map, 90.0),
    "sos": (section_sos, 45.0),
    "kernel": (section_kernel, 110.0),
    "sampled": (section_sampled, 50.0),
    "chain": (section_chain, 60.0),
    "reach": (section_reach, 40.0),
    "no-collision": (section_no_collision, 25.0),
    "sweep": (section_sweep, 90.0),
    "hj": (section_hj, 15.0),
}


#: ``VISCERT_BENCH_BUDGET_SCALE=3`` multiplies every budget (a loaded machine: at a load of
#: 8 on 2 cores wall times are 3-5x those of an idle one).
BUDGET_SCALE = float(os.environ.get("VISCERT_BENCH_BUDGET_SCALE", "1"))


def run_sections(names: list[str]) -> int:
    """Run each named section in its own process under its budget; 1 if any failed."""
    failed = 0
    for name in names:
        budget = SECTIONS[name][1] * BUDGET_SCALE
        argv = [sys.executable, os.path.abspath(__file__), "--section", name]
        start = time.perf_counter()
        try:
            done = subprocess.run(argv, timeout=budget, check=False)
        except subprocess.TimeoutExpired:
            print(f"  [{name}: stopped at its budget of {budget:.0f} s, figures above partial]")
            failed = 1
            continue
        seconds = time.perf_counter() - start
        status = "" if done.returncode == 0 else f", FAILED (exit {done.returncode})"
        print(f"  [{name}: {seconds:.0f} s of its {budget:.0f} s budget{status}]", flush=True)
        failed |= done.returncode != 0
    return failed


def main(argv: list[str]) -> int:
    if argv[:1] == ["--section"]:
        SECTIONS[argv[1]][0]()
        return 0
    unknown = [a for a in argv if a not in SECTIONS]
    if unknown:
        print(f"sections: got {unknown}, expected some of {list(SECTIONS)}", file=sys.stderr)
        return 2
    os.environ.setdefault("PYTHONUNBUFFERED", "1")  # each section's lines as they come
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs", flush=True)
    return run_sections(argv or list(SECTIONS))


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
