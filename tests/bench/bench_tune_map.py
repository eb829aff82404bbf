"""Benchmark of the main job (issue 13: ``viscert tune --map``, cold < 20 s), with its baseline
measured in the same run.

* ``viscert tune --map --json`` as a whole process on the built-in map: cold (a fresh, empty
  derivation cache, ``VISCERT_CACHE_DIR`` pointing at a new folder: the first run on a
  machine) and warm (the same folder again: every later run). The two printed plans must be
  equal (``plans_equal_cold_warm`` 1: a cache that changed a proof would show here).
* Baseline: a warm ``viscert certify`` process (start-up plus one interval certificate), timed
  in the same run, so that the ratios compare runs on a shared machine.
* ``--profile``: the warm job in process under cProfile, its wall time split over the stages
  named in :data:`STAGES` (cumulative time of each stage's entry point; they nest, so the
  shares need not add up to 100 %).

Run alone: ``python bench_tune_map.py [--profile] [--against PYTHON]`` (from tests/bench;
``--against``: the same figures for the viscert of another interpreter, e.g. a venv with the
commit before a change installed, and the ratios this / that), or as the ``tune-map``
section of ``make bench``. Each process is timed in wall and CPU seconds (user + system: on a
shared machine the wall time mostly measures the others).
"""

from __future__ import annotations

import os
import pstats
import sys
import tempfile

from bench_kernel import timed_process

#: Warm baseline processes timed (the best is kept).
BASELINE_REPEATS = 3
#: Stage name -> (module file suffix, function name) of its entry point, for ``--profile``.
STAGES: dict[str, tuple[str, str]] = {
    "follower tubes": ("mission/follower_tube.py", "march"),
    "leader tube": ("mission/leader_tube.py", "leader_tube"),
    "ultimate-bound search": ("invariance/ultimate.py", "certify_ultimate"),
    "gain regions": ("gains/region.py", "gain_region"),
    "tuning (all of it)": ("gains/tuning.py", "tune"),
    "clearance": ("mission/clearance.py", "prove_clearance"),
    "replays": ("mission/simulation.py", "simulate_mission"),
    "sympy / codegen": ("models/derivation_cache.py", "cached"),
}


_run = timed_process


def benchmark(python: str = sys.executable, plans: list[str] | None = None) -> dict[str, float]:
    """Seconds (wall and CPU) of ``tune --map`` cold and warm and of the warm-certify
    baseline, and the ratios of the wall times; ``python``: the interpreter whose viscert
    runs (another installation, e.g. of the commit before a change); ``plans``: gets the
    printed plan appended."""
    viscert = [python, "-m", "viscert.cli.main"]
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        tune = [*viscert, "tune", "--map", "--json", "--out", os.path.join(tmp, "r")]
        cache = os.path.join(tmp, "cache-tune")
        out["tune_map_cold_s"], out["tune_map_cold_cpu_s"], cold_plan = _run(tune, cache)
        out["tune_map_warm_s"], out["tune_map_warm_cpu_s"], warm_plan = _run(tune, cache)
        out["plans_equal_cold_warm"] = float(cold_plan == warm_plan and bool(cold_plan))
        if plans is not None:
            plans.append(warm_plan)
        certify = [*viscert, "certify"]
        base_cache = os.path.join(tmp, "cache-certify")
        _run(certify, base_cache)  # fill its cache
        runs = [_run(certify, base_cache) for _ in range(BASELINE_REPEATS)]
        out["baseline_certify_warm_s"] = min(r[0] for r in runs)
        out["baseline_certify_warm_cpu_s"] = min(r[1] for r in runs)
    base = out["baseline_certify_warm_s"]
    out["ratio_cold_over_baseline"] = out["tune_map_cold_s"] / base
    out["ratio_warm_over_baseline"] = out["tune_map_warm_s"] / base
    cpu_base = out["baseline_certify_warm_cpu_s"]
    out["cpu_ratio_cold_over_baseline"] = out["tune_map_cold_cpu_s"] / cpu_base
    out["cpu_ratio_warm_over_baseline"] = out["tune_map_warm_cpu_s"] / cpu_base
    return out


def profile_split() -> dict[str, float]:
    """Seconds of the warm job under cProfile (a fresh process, the derivation cache filled by
    a first run) and the cumulative seconds of each stage in STAGES."""
    viscert = [sys.executable, "-m", "cProfile", "-o"]
    with tempfile.TemporaryDirectory() as tmp:
        cache, stats_file = os.path.join(tmp, "cache"), os.path.join(tmp, "tune.pstats")
        tail = ["-m", "viscert.cli.main", "tune", "--map", "--json", "--out", tmp + "/r"]
        _run([sys.executable, *tail], cache)  # fills the derivation cache
        _run([*viscert, stats_file, *tail], cache)
        entries = pstats.Stats(stats_file).stats  # type: ignore[attr-defined]
    total = max(figures[3] for figures in entries.values())
    out = {"warm_profiled_s": total}
    for stage, (suffix, function) in STAGES.items():
        out[stage] = sum(
            figures[3]
            for (file, _, name), figures in entries.items()
            if file.endswith(suffix) and name == function
        )
    return out


def report_lines(figures: dict[str, float]) -> list[str]:
    return [f"{key:32s} {value:.4g}" for key, value in figures.items()]


def main(argv: list[str]) -> int:
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs", flush=True)
    plans: list[str] = []
    figures = benchmark(plans=plans)
    for line in report_lines(figures):
        print("  " + line, flush=True)
    if "--against" in argv:  # the same figures for another installation, in the same run
        other = argv[argv.index("--against") + 1]
        print(f"  -- the same with {other} --", flush=True)
        theirs = benchmark(other, plans)
        for line in report_lines(theirs):
            print("  " + line, flush=True)
        for key in (
            "tune_map_cold_s",
            "tune_map_warm_s",
            "tune_map_cold_cpu_s",
            "tune_map_warm_cpu_s",
        ):
            print(f"  this / that {key:24s} {figures[key] / theirs[key]:.3f}")
        print(f"  the same plan printed by both: {plans[0] == plans[1] and bool(plans[0])}")
    if "--profile" in argv:
        split = profile_split()
        total = split["warm_profiled_s"]
        print(f"  warm job under cProfile (fresh process): {total:.2f} s")
        for stage, seconds in split.items():
            if stage != "warm_profiled_s":
                print(f"    {stage:28s} {seconds:7.2f} s  {100 * seconds / total:5.1f} %")
    print(f"load average {os.getloadavg()[0]:.1f} at the end", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
