"""Benchmark of issue 13 (start-up and interval kernel), each figure with its baseline measured
in the same run.

* Interval certificate, all faces, in process: the generated kernels (stacked boxes and
  midpoints, combined parts+gradients program, arb re-check skipping the form the float pass saw
  fail) against the reference path they replace: the op-by-op interpreter, separate programs,
  the natural form always tried first in arb. The share of the arb re-check is timed apart.
* ``viscert certify`` as a whole process: a cold derivation cache (first run on a machine) and a
  warm one (every later run), against the cache switched off (what every run cost before).
* ``viscert tune --map`` as a whole process, cold cache and warm cache (the cache switched off
  costs what a cold cache costs: not run a third time).
* z3 on the front face (:mod:`bench_z3`): only when z3-solver is installed in the benchmark's
  environment (it is not a dependency); otherwise the line says so. Timed in the same run as
  the kernels, so "all 12 faces by the kernels vs the front face alone by z3" is a ratio of
  one run.

The scenario is issue 13's (alpha 30 deg, L_s 5, r_d 2, r_0 .25, u_LM 1, w_LM .5, k1 3, k2 2),
written out: the package's default scenario has changed since (law los-measured, L_s 4, ...).
``--no-process`` skips the whole-process figures (``--no-tune`` only ``tune --map``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from typing import Any

import bench_z3
from viscert.arithmetic import interval_codegen
from viscert.invariance import branch_and_bound as bb
from viscert.invariance import margin_enclosure as me
from viscert.invariance import refutation as rf
from viscert.models.numeric import face_models
from viscert.models.parameters import LawKind, Scenario, default_scenario

#: Repetitions of each in-process measurement; the best is kept (the machine is shared).
REPEATS = 7
#: Repetitions of each whole-process measurement.
PROCESS_REPEATS = 3
#: Repetitions of z3's front-face query (seconds each on los-measured: only the los row).
Z3_REPEATS = 3
#: The rows that time z3 too (the goal of issue 13 is stated for the line-of-sight law).
Z3_ROWS = ("los",)
#: Report CPU seconds (user + system) instead of wall seconds: ``VISCERT_BENCH_CPU=1``.
CPU_TIME = os.environ.get("VISCERT_BENCH_CPU", "") == "1"
#: The clock of the in-process measurements (the same choice).
CLOCK = time.process_time if CPU_TIME else time.perf_counter


@contextlib.contextmanager
def reference_path() -> Iterator[None]:
    """The interval certificate as it ran before the kernels (the baseline)."""
    programs, upper = bb.model_programs, bb.arb_upper

    def unstacked(*args: Any) -> me.FacePrograms:
        return dataclasses.replace(programs(*args), combined=None)

    def natural_first(*args: Any, **kwargs: Any) -> Any:
        kwargs["natural_first"] = True
        return upper(*args, **kwargs)

    with contextlib.ExitStack() as stack:
        patch = stack.enter_context(_patches())
        patch(me, "run", interval_codegen.interpret)
        patch(rf, "run", interval_codegen.interpret)
        patch(bb, "model_programs", unstacked)
        patch(bb, "arb_upper", natural_first)
        yield


@contextlib.contextmanager
def _patches() -> Iterator[Callable[[Any, str, Any], None]]:
    saved: list[tuple[Any, str, Any]] = []

    def patch(owner: Any, name: str, value: Any) -> None:
        saved.append((owner, name, getattr(owner, name)))
        setattr(owner, name, value)

    try:
        yield patch
    finally:
        for owner, name, value in reversed(saved):
            setattr(owner, name, value)


@contextlib.contextmanager
def recheck_clock(spent: list[float]) -> Iterator[None]:
    """Accumulate the seconds of every arb re-check (``_Search.recheck``) into ``spent``."""
    original = bb._Search.recheck

    def timed(self: Any) -> Any:
        start = CLOCK()
        try:
            return original(self)
        finally:
            spent.append(CLOCK() - start)

    bb._Search.recheck = timed  # type: ignore[method-assign]
    try:
        yield
    finally:
        bb._Search.recheck = original  # type: ignore[method-assign]


#: Issue 13's scenario (the law is added per row).
ISSUE_SCENARIO = {
    "alpha": math.radians(30.0),
    "L_s": 5.0,
    "r_d": 2.0,
    "r_0": 0.25,
    "u_LM": 1.0,
    "w_LM": 0.5,
    "k1": 3.0,
    "k2": 2.0,
}


def issue_scenario(law: LawKind) -> Scenario:
    """Issue 13's scenario under ``law`` (every other field the package default)."""
    fields = {**default_scenario().to_dict(), **ISSUE_SCENARIO, "law": law.value}
    return Scenario.from_dict(fields)


def scenarios() -> dict[str, Scenario]:
    return {
        "los": issue_scenario(LawKind.LOS),
        "los-measured": issue_scenario(LawKind.LOS_MEASURED),
    }


def certificate(scenario: Scenario) -> tuple[float, float, tuple[Any, ...]]:
    """Best (seconds, arb re-check seconds, face results) over REPEATS runs of all faces."""
    models = face_models(scenario.law.kind, scenario.include_collision)
    [bb.bound_face(m, scenario) for m in models]  # generate the kernels before timing
    best = (float("inf"), 0.0, ())
    for _ in range(REPEATS):
        spent: list[float] = []
        with recheck_clock(spent):
            start = CLOCK()
            faces = tuple(bb.bound_face(m, scenario) for m in models)
            total = CLOCK() - start
        if total < best[0]:
            best = (total, sum(spent), faces)
    return best


def _digest(faces: tuple[Any, ...]) -> list[tuple[str, str, float, int]]:
    return [(f.name, f.verdict.value, f.margin, f.boxes) for f in faces]


def z3_front_face(scenario: Scenario) -> dict[str, float] | None:
    """Best of REPEATS of z3's front-face query (None: z3 is not installed here)."""
    if not bench_z3.available():
        return None
    runs = [bench_z3.front_face(scenario, clock=CLOCK) for _ in range(Z3_REPEATS)]
    seconds, answers = min(runs)
    return {"z3_front_s": seconds, "z3_proved": float(all(a == "unsat" for a in answers))}


def interval_figures() -> dict[str, dict[str, float]]:
    out = {}
    for label, scenario in scenarios().items():
        new_s, new_arb, new_faces = certificate(scenario)
        with reference_path():
            old_s, old_arb, old_faces = certificate(scenario)
        z3 = z3_front_face(scenario) if label in Z3_ROWS else None
        if z3 is not None:
            z3["ratio_z3_over_kernel"] = z3["z3_front_s"] / new_s
        out[label] = {
            **(z3 or {}),
            "kernel_s": new_s,
            "kernel_arb_recheck_s": new_arb,
            "interpreter_s": old_s,
            "interpreter_arb_recheck_s": old_arb,
            "speedup": old_s / new_s,
            "boxes": float(sum(f.boxes for f in new_faces)),
            "same_verdicts_and_boxes": float(
                [d[:2] + d[3:] for d in _digest(new_faces)]
                == [d[:2] + d[3:] for d in _digest(old_faces)]
            ),
        }
    return out


def timed_process(argv: list[str], cache: str) -> tuple[float, float, str]:
    """(wall seconds, CPU seconds (user + system), stdout) of one process run with the
    derivation cache ``cache``; raises on a crash (an exit other than a verdict's)."""
    env = {**_installed_environment(), "VISCERT_CACHE_DIR": cache}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(argv, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode not in (0, 1, 3):
        raise RuntimeError(f"{argv}: exit {done.returncode}: {done.stderr[-400:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.stdout


def _process(argv: list[str], cache: str) -> float:
    """Seconds of the process: wall time, or its CPU time (user + system) with CPU_TIME set
    (on a machine shared by many jobs, wall time mostly measures the others)."""
    wall, cpu, _ = timed_process(argv, cache)
    return cpu if CPU_TIME else wall


def _installed_environment() -> dict[str, str]:
    """This environment as an installed viscert sees it: Python writes (and then reads) its
    bytecode. With PYTHONDONTWRITEBYTECODE set (some shells and CI images set it) every
    process compiles every module it imports again, ~0.1-0.2 s of a warm ``certify``."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def process_figures(*, with_tune: bool = True) -> dict[str, float]:
    """Whole-process seconds: cold cache, warm cache, and for ``certify`` the cache off (best
    of PROCESS_REPEATS; ``tune --map`` once each)."""
    viscert = [sys.executable, "-m", "viscert.cli.main"]
    out: dict[str, float] = {}
    commands = {"certify": [*viscert, "certify"]}
    with tempfile.TemporaryDirectory() as tmp:
        if with_tune:
            commands["tune --map"] = [*viscert, "tune", "--map", "--out", os.path.join(tmp, "r")]
        out["help_s"] = min(_process([*viscert, "--help"], "off") for _ in range(PROCESS_REPEATS))
        for name, argv in commands.items():
            repeats = PROCESS_REPEATS if name == "certify" else 1
            colds, warms = [], []
            for i in range(repeats):
                cache = os.path.join(tmp, f"cache-{name}-{i}")
                colds.append(_process(argv, cache))
                warms.append(_process(argv, cache))
            out[f"{name} cold_cache_s"] = min(colds)
            out[f"{name} warm_cache_s"] = min(warms)
            out[f"{name} ratio_cold_over_warm"] = min(colds) / min(warms)
            if name == "certify":  # for tune --map "off" is "cold" again: not run twice
                out[f"{name} cache_off_s"] = min(_process(argv, "off") for _ in range(repeats))
                out[f"{name} ratio_off_over_warm"] = out[f"{name} cache_off_s"] / min(warms)
    return out


def z3_line() -> str:
    if not bench_z3.available():  # optional: only in the benchmark's own env
        return "z3-solver not installed in this environment: no z3 front-face baseline"
    return (
        "z3: the front face alone, polynomialised as the SOS method does, every leader "
        "vertex (bench_z3.py); ratio = z3 front face / kernels on all faces"
    )


def report_lines(intervals: dict[str, dict[str, float]], processes: dict[str, float]) -> list[str]:
    lines = [f"clock: {'CPU seconds (user + system)' if CPU_TIME else 'wall seconds'}"]
    for label, f in intervals.items():
        lines.append(
            f"{label:22s} kernel {1e3 * f['kernel_s']:7.1f} ms (arb re-check "
            f"{1e3 * f['kernel_arb_recheck_s']:5.1f} ms), "
            f"interpreter {1e3 * f['interpreter_s']:7.1f} ms "
            f"(arb {1e3 * f['interpreter_arb_recheck_s']:5.1f} ms): {f['speedup']:.2f}x, "
            f"{int(f['boxes'])} boxes, same verdicts/boxes {bool(f['same_verdicts_and_boxes'])}"
        )
        if "z3_front_s" in f:
            lines.append(
                f"{'':22s} z3 front face alone {1e3 * f['z3_front_s']:7.1f} ms "
                f"(proved {bool(f['z3_proved'])}): kernels on all faces "
                f"{f['ratio_z3_over_kernel']:.1f}x faster"
            )
    for key, value in processes.items():
        lines.append(f"{key:34s} {value:8.3f}")
    lines.append(z3_line())
    return lines


if __name__ == "__main__":
    processes = (
        {} if "--no-process" in sys.argv else process_figures(with_tune="--no-tune" not in sys.argv)
    )
    for line in report_lines(interval_figures(), processes):
        print(line, flush=True)
