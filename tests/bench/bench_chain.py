"""Benchmark of ``viscert chain`` (issue 14): the longest certified chain and its cost.

Measured: one two-robot certificate (``certify``, interval method) as the baseline, then the
chain of the default formation and gains (LOS law) and the chain with gains tuned per link,
each with its ``max_certified_length``. Run: ``cd tests/bench && python bench_chain.py``.
"""

from __future__ import annotations

import dataclasses
import time

from viscert.convoy import certify_chain
from viscert.invariance.certify import certify
from viscert.models.parameters import FollowerLaw, LawKind, default_scenario

#: Robots asked for: more than either chain certifies.
ROBOTS = 5


def benchmark() -> dict[str, float]:
    """Seconds of each run, the certified lengths and the ratios to one certificate."""
    scenario = dataclasses.replace(default_scenario(), law=FollowerLaw(LawKind.LOS))
    certify(scenario, method="interval")  # warm up code generation
    start = time.perf_counter()
    certify(scenario, method="interval")
    one = time.perf_counter() - start
    start = time.perf_counter()
    given = certify_chain(scenario, ROBOTS)
    given_s = time.perf_counter() - start
    start = time.perf_counter()
    tuned = certify_chain(scenario, ROBOTS, tune=True)
    tuned_s = time.perf_counter() - start
    return {
        "certificate_s": one,
        "chain_given_s": given_s,
        "chain_given_length": float(given.max_certified_length),
        "chain_tuned_s": tuned_s,
        "chain_tuned_length": float(tuned.max_certified_length),
        "given_over_certificate": given_s / one,
        "tuned_over_certificate": tuned_s / one,
    }


if __name__ == "__main__":
    for key, value in benchmark().items():
        print(f"{key:<26}{value:10.3f}")
