"""Benchmark of the SOS method beside the interval method, on the same questions, in one run.

Questions: (1) certify the default line-of-sight gains; (2) the least k1 at k2 = 2. For SOS
the polynomialisation (sympy, cached once per process), the one SDP and the exact check are
timed apart; the interval method answers (1) with :func:`viscert.invariance.certify.certify` and (2)
with :func:`viscert.gains.region.gain_region`.
"""

from __future__ import annotations

import time
from typing import Any

from viscert.invariance.sos import sos_search
from viscert.models.parameters import default_scenario

#: The k2 of the least-k1 question.
K2_QUERY = 2.0
DEGREES = (4, 6)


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
    return lines


if __name__ == "__main__":
    print("\n".join(report_lines(benchmark())))
