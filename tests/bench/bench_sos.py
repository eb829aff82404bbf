"""Benchmark of the SOS method beside the interval method, on the same questions, in one run.

Questions: (1) certify the default line-of-sight gains; (2) the least k1 at k2 = 2. For SOS
the polynomialisation (sympy, cached once per process), the one SDP and the exact check are
timed apart; the interval method answers (1) with :func:`viscert.invariance.certify.certify` and (2)
with :func:`viscert.gains.region.gain_region`.

Issue 13 (:func:`backends`): the least k1 at k2 = 2, degree 4, exact check included, by the
direct Clarabel back end against the cvxpy path (the baseline), in the same run, each the
best of REPEATS; and a sweep of SWEEP_K1 certificates at different gains (what a bisection
or a gain region re-solves), where the conditions are derived once. ``--profile`` prints
cProfile's top entries of one direct least-k1 search.
"""

from __future__ import annotations

import os
import time
from typing import Any

from viscert.invariance.sos import sos_search
from viscert.invariance.sos.backends import SosBackend
from viscert.models.parameters import Scenario, default_scenario

#: The k2 of the least-k1 question.
K2_QUERY = 2.0
DEGREES = (4, 6)
#: Runs of each back end; the best is reported (the machine is shared and noisy).
REPEATS = 5
#: Total seconds as CPU time (user + system, all threads) with ``VISCERT_BENCH_CPU=1``: on a
#: shared machine wall time mostly measures the other jobs. The stages stay wall seconds.
CPU_TIME = os.environ.get("VISCERT_BENCH_CPU", "") == "1"
CLOCK = time.process_time if CPU_TIME else time.perf_counter
#: The k1 values of the gain sweep (each one SOS certificate at k2 = K2_QUERY).
SWEEP_K1 = (1.5, 1.75, 2.0, 2.5, 3.0, 4.0)


def _los() -> Scenario:
    """The default scenario with the line-of-sight law named explicitly."""
    return Scenario.from_dict({**default_scenario().to_dict(), "law": "los"})


def _least_k1(backend: SosBackend) -> dict[str, Any]:
    rows = []
    sos_search(_los(), degree=4, mode="least_k1", k2=K2_QUERY, backend=backend)  # warm
    for _ in range(REPEATS):
        start = CLOCK()
        run = sos_search(_los(), degree=4, mode="least_k1", k2=K2_QUERY, backend=backend)
        rows.append(
            {
                "total_s": CLOCK() - start,
                "polynomial_s": run.seconds_polynomial,
                "build_s": run.sdp.seconds - run.sdp.solver_seconds,
                "solver_s": run.sdp.solver_seconds,
                "exact_check_s": run.seconds_check,
                "verified": run.verified,
                "k1": None if run.k1 is None else float(run.k1),
            }
        )
    best = {key: min(r[key] for r in rows) for key in rows[0] if key.endswith("_s")}
    return {**best, "verified": all(r["verified"] for r in rows), "k1": rows[-1]["k1"]}


def _sweep(backend: SosBackend) -> dict[str, Any]:
    import dataclasses

    from viscert.invariance.sos import certificate_of_run
    from viscert.models.parameters import Gains

    start = time.perf_counter()
    verdicts = []
    for k1 in SWEEP_K1:
        scenario = dataclasses.replace(_los(), gains=Gains(k1, K2_QUERY))
        run = sos_search(scenario, degree=4, mode="margin", backend=backend)
        verdicts.append(certificate_of_run(scenario, run).verdict.value)
    return {"total_s": time.perf_counter() - start, "verdicts": verdicts}


def backends() -> dict[str, Any]:
    """Direct Clarabel vs the cvxpy path on the same questions, with their ratios."""
    from viscert.invariance.sos.reuse import fresh_conditions

    start = time.perf_counter()
    fresh_conditions(_los(), degree=4)
    cold_polynomial_s = time.perf_counter() - start
    least = {b.value: _least_k1(b) for b in SosBackend}
    sweep = {b.value: _sweep(b) for b in SosBackend}
    return {
        "cold_polynomial_s": cold_polynomial_s,
        "least_k1": least,
        "ratio_least_k1": least["cvxpy"]["total_s"] / least["clarabel"]["total_s"],
        "ratio_least_k1_sdp": (least["cvxpy"]["build_s"] + least["cvxpy"]["solver_s"])
        / (least["clarabel"]["build_s"] + least["clarabel"]["solver_s"]),
        "sweep": sweep,
        "ratio_sweep": sweep["cvxpy"]["total_s"] / sweep["clarabel"]["total_s"],
    }


def backend_lines(result: dict[str, Any]) -> list[str]:
    """Readable lines of :func:`backends`."""
    clock = "CPU" if CPU_TIME else "wall"
    lines = [
        f"sos least k1 at k2 = 2, degree 4, exact check included (total: {clock} seconds; best of "
        f"{REPEATS}); conditions derived once per scenario ({result['cold_polynomial_s']:.3f} s"
        " cold, then cached across gains):"
    ]
    for name, r in result["least_k1"].items():
        lines.append(
            f"  {name:8s}: total {r['total_s'] * 1e3:6.1f} ms = conditions "
            f"{r['polynomial_s'] * 1e3:5.1f} + build {r['build_s'] * 1e3:6.1f} + Clarabel "
            f"{r['solver_s'] * 1e3:5.1f} + exact check {r['exact_check_s'] * 1e3:5.1f} ms; "
            f"k1 {r['k1']}, verified {r['verified']}"
        )
    lines.append(
        f"  ratio cvxpy / direct: {result['ratio_least_k1']:.1f}x whole search, "
        f"{result['ratio_least_k1_sdp']:.1f}x the SDP (build + solve)"
    )
    for name, r in result["sweep"].items():
        lines.append(
            f"sos sweep of {len(SWEEP_K1)} certificates (k1 in {SWEEP_K1}, k2 = 2), {name:8s}: "
            f"{r['total_s']:.3f} s, {r['verdicts']}"
        )
    lines.append(f"  ratio cvxpy / direct: {result['ratio_sweep']:.1f}x")
    return lines


def profile_lines(top: int = 12) -> list[str]:
    """cProfile's top entries (cumulative) of one direct least-k1 search, warm."""
    import cProfile
    import io
    import pstats

    sos_search(_los(), degree=4, mode="least_k1", k2=K2_QUERY)
    profiler = cProfile.Profile()
    profiler.runcall(sos_search, _los(), degree=4, mode="least_k1", k2=K2_QUERY)
    text = io.StringIO()
    pstats.Stats(profiler, stream=text).sort_stats("cumulative").print_stats(top)
    return text.getvalue().splitlines()


def _sos(degree: int, mode: str) -> dict[str, Any]:
    start = time.perf_counter()
    run = sos_search(default_scenario(), degree=degree, mode=mode, k2=K2_QUERY)
    total = time.perf_counter() - start
    front = max(run.sdp.sizes) if run.sdp.sizes else 0
    return {
        "degree": degree,
        "conditions": len(run.certificates),
        "largest_gram": front,
        "gram_sizes": sorted(set(run.sdp.sizes)),
        "sdp_status": run.sdp.status.value,
        "sdp_s": run.sdp.seconds,
        "solver_s": run.sdp.solver_seconds,
        "exact_check_s": run.seconds_check,
        "polynomial_s": run.seconds_polynomial,
        "total_s": total,
        "verified": run.verified,
        "k1": None if run.k1 is None else float(run.k1),
    }


def benchmark() -> dict[str, Any]:
    """{"sos": {question: [per degree]}, "interval": {question: {...}}}."""
    from viscert.gains.region import gain_region
    from viscert.invariance.certify import certify

    out: dict[str, Any] = {"sos": {"certify": [], "least_k1": []}, "interval": {}}
    out["backends"] = backends()
    for degree in DEGREES:
        out["sos"]["certify"].append(_sos(degree, "margin"))
        out["sos"]["least_k1"].append(_sos(degree, "least_k1"))
    start = time.perf_counter()
    cert = certify(default_scenario(), method="interval")
    out["interval"]["certify"] = {
        "verdict": cert.verdict.value,
        "margin": cert.margin,
        "total_s": time.perf_counter() - start,
    }
    start = time.perf_counter()
    region = gain_region(default_scenario(), k2=K2_QUERY)
    out["interval"]["least_k1"] = {"k1": region.k1_min, "total_s": time.perf_counter() - start}
    return out


def report_lines(result: dict[str, Any]) -> list[str]:
    """Readable lines of :func:`benchmark`'s result (used here and by ``make bench``)."""
    lines = []
    for question, rows in result["sos"].items():
        for r in rows:
            lines.append(
                f"sos {question:8s} degree {r['degree']}: {r['conditions']} conditions, Gram sizes "
                f"{r['gram_sizes']}, SDP {r['sdp_s']:.2f} s (Clarabel {r['solver_s']:.2f} s, "
                f"{r['sdp_status']}), exact check "
                f"{r['exact_check_s']:.2f} s, verified {r['verified']}, k1 {r['k1']}"
            )
    for question, r in result["interval"].items():
        lines.append(f"interval {question:8s}: {r}")
    return lines + backend_lines(result["backends"])


if __name__ == "__main__":
    import sys

    if "--profile" in sys.argv:
        print("\n".join(profile_lines()))
    elif "--backends" in sys.argv:
        print("\n".join(backend_lines(backends())))
    else:
        print("\n".join(report_lines(benchmark())))
