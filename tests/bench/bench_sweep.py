"""Benchmark of ``viscert sweep`` (issue 13): points per second on 1 and 2 local workers, and
the cost per point against one ``viscert certify`` process per point, in the same run.

The sweep is a grid of line-of-sight certificates (k1 x w_LM, certified and refuted points).
Each embedded cluster is started and every worker warmed up (its first certificate derives
the model) before the clock starts: points/s is the steady state; start-up is printed apart.
Goal: >= 1.8x with 2 workers (on a machine with 2 idle cores: the figure is only as good as
the machine is quiet; the load average is printed with it). The baseline in the same run is
the previous scheme: one task per point (``MAX_CHUNK = 1``) on a cluster with Dask's default
background settings (no :data:`viscert.sweep.cluster.QUIET`); beside the workers' CPU seconds
per point, this process's (the embedded cluster's scheduler, its nannies and the client
live in it) shows the overhead that shares the cores with the workers.

    python tests/bench/bench_sweep.py [POINTS_PER_AXIS]
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import viscert.sweep.cluster as cluster
import viscert.sweep.runner as runner
from viscert.sweep import parse_spec, run_sweep
from viscert.sweep.cluster import sweep_client

#: Points per axis of the benchmark grid (k1 x w_LM) and single-process certify runs timed.
DEFAULT_PER_AXIS = 7
PROCESS_RUNS = 3


def spec_text(per_axis: int) -> str:
    return f"""
question = "certify"
[fixed]
law = "los"
[axes]
k1 = {{ start = 1.0, stop = 4.0, num = {per_axis} }}
w_lm = {{ start = 0.1, stop = 0.9, num = {per_axis} }}
"""


def warm_up() -> str:
    """One certificate in the worker: imports and derives the model before the clock."""
    from viscert.invariance.certify import certify
    from viscert.models.parameters import default_scenario

    return certify(default_scenario()).verdict.value


def cpu_seconds() -> float:
    """CPU seconds (user + system) of this process so far (run in each worker)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def sweep_rate(spec: Any, workers: int, *, previous: bool = False) -> dict[str, float]:
    """Start-up seconds, sweep seconds, points/s on ``workers`` embedded workers, and the CPU
    seconds per point of the workers and of this process (scheduler, nannies and client: on
    a loaded machine wall time mostly measures the other jobs; CPU per point shows whether
    the workers themselves scale, and what the rest costs). ``previous``: the baseline (one
    task per point, Dask's default background settings)."""
    saved = runner.MAX_CHUNK, cluster.QUIET
    if previous:
        runner.MAX_CHUNK, cluster.QUIET = 1, ()
    try:
        start = time.perf_counter()
        with sweep_client(None, workers) as client:
            client.run(warm_up)
            before = sum(client.run(cpu_seconds).values())
            client_before = time.process_time()
            ready = time.perf_counter()
            result = run_sweep(spec, client)
            done = time.perf_counter()
            client_cpu = time.process_time() - client_before
            cpu = sum(client.run(cpu_seconds).values()) - before
    finally:
        runner.MAX_CHUNK, cluster.QUIET = saved
    assert result.failed == 0 and len(result.rows) == spec.size
    return {
        "startup_s": ready - start,
        "sweep_s": done - ready,
        "points_per_s": spec.size / (done - ready),
        "cpu_s_per_point": cpu / spec.size,
        "client_cpu_s_per_point": client_cpu / spec.size,
    }


def certify_process_s(spec: Any) -> float:
    """Mean wall seconds of one ``viscert certify`` process for the first points."""
    viscert = str(Path(sys.executable).parent / "viscert")
    points = list(spec.points())[:PROCESS_RUNS]
    start = time.perf_counter()
    for point in points:
        v = dict(point.values)
        subprocess.run(
            [viscert, "certify", "--law", "los", "--k1", repr(v["k1"]), "--w-lm", repr(v["w_lm"])],
            capture_output=True,
            check=False,
        )
    return (time.perf_counter() - start) / len(points)


def benchmark(per_axis: int = DEFAULT_PER_AXIS) -> dict[str, float]:
    spec = parse_spec(tomllib.loads(spec_text(per_axis)))
    load = os.getloadavg()[0]
    one = sweep_rate(spec, 1)
    two = sweep_rate(spec, 2)
    one_base = sweep_rate(spec, 1, previous=True)
    two_base = sweep_rate(spec, 2, previous=True)
    process = certify_process_s(spec)
    return {
        "points": spec.size,
        "load_average_1min_start": load,
        "load_average_1min_end": os.getloadavg()[0],
        "startup_1_worker_s": one["startup_s"],
        "startup_2_workers_s": two["startup_s"],
        "points_per_s_1_worker": one["points_per_s"],
        "points_per_s_2_workers": two["points_per_s"],
        "speedup_2_over_1": two["points_per_s"] / one["points_per_s"],
        "worker_cpu_s_per_point_1": one["cpu_s_per_point"],
        "worker_cpu_s_per_point_2": two["cpu_s_per_point"],
        "client_cpu_s_per_point_2": two["client_cpu_s_per_point"],
        "baseline_points_per_s_1_worker": one_base["points_per_s"],
        "baseline_points_per_s_2_workers": two_base["points_per_s"],
        "baseline_speedup_2_over_1": two_base["points_per_s"] / one_base["points_per_s"],
        "baseline_worker_cpu_s_per_pt_2": two_base["cpu_s_per_point"],
        "baseline_client_cpu_s_per_pt_2": two_base["client_cpu_s_per_point"],
        "ratio_2_workers_over_baseline": two["points_per_s"] / two_base["points_per_s"],
        "certify_process_s_per_point": process,
        "sweep_2_workers_s_per_point": 1.0 / two["points_per_s"],
        "ratio_process_over_sweep_point": process * two["points_per_s"],
    }


def main() -> None:
    per_axis = int(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_PER_AXIS
    for key, value in benchmark(per_axis).items():
        print(f"  {key:32s} {value:.4g}")


if __name__ == "__main__":
    main()
