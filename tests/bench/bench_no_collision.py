"""Benchmark of issue 16: wall time of 1,000 random valid ``--no-collision`` certificates.

Each certificate is ``certify(scenario)`` (method auto: sampling, then the interval method
when sampling refutes nothing), in process, for a seeded random valid scenario without the
collision face: the line-of-sight law (the class of the issue: side faces that reach r = 0)
and, for a quarter of the draws each, the fixed law and the law without feed-forward. Before
the fix 13 % of the refutable line-of-sight cases never returned (the counterexample replay
from r = 0); now every replay has a work budget. Prints the slowest runs and the
distribution of the times, per law and per verdict, and the outcomes and the slowest of
every replay run (each certificate replays up to SIMULATED_CANDIDATES counterexamples; the
replay function is wrapped to count them, nothing else is changed). Code generation is
warmed up for every law before the clock starts.

    nice python tests/bench/bench_no_collision.py [N] [SEED]
"""

from __future__ import annotations

import math
import sys
import time
from collections import Counter
from typing import Any

import numpy as np
from viscert.invariance import simulate as simulate_module
from viscert.invariance.certificate import Counterexample
from viscert.invariance.certify import certify
from viscert.models.errors import ParameterError
from viscert.models.parameters import (
    FollowerLaw,
    Formation,
    Gains,
    LawKind,
    LeaderBounds,
    Scenario,
    Sensor,
)

#: Certificates per run and the seed of the draws.
DEFAULT_COUNT = 1_000
DEFAULT_SEED = 16
#: The law of each draw (line of sight twice as often: the class of the issue).
LAWS = (LawKind.LOS, LawKind.LOS, LawKind.FIXED, LawKind.LOS_MEASURED)
#: Slowest runs listed.
SLOWEST = 5


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def random_scenario(rng: np.random.Generator) -> Scenario:
    """A random valid scenario without the collision face (redrawn until it validates)."""
    while True:
        alpha = math.radians(rng.uniform(1.0, 89.0))
        L_s = _log_uniform(rng, 0.1, 100.0)
        r_d = rng.uniform(0.01, 0.99) * L_s * math.cos(alpha)
        r_0 = rng.uniform(0.0, 0.5) * r_d
        law = LAWS[int(rng.integers(len(LAWS)))]
        gamma = rng.uniform(-math.pi / 2, math.pi / 2) if law is LawKind.FIXED else 0.0
        try:
            return Scenario(
                Formation(r_0=r_0, r_d=r_d, sensor=Sensor(alpha=alpha, L_s=L_s)),
                LeaderBounds(_log_uniform(rng, 1e-3, 10.0), _log_uniform(rng, 1e-3, 10.0)),
                Gains(_log_uniform(rng, 1e-2, 100.0), _log_uniform(rng, 1e-2, 100.0)),
                FollowerLaw(law, gamma),
                include_collision=False,
            )
        except ParameterError:
            continue


def _counting_replays(replays: list[tuple[float, str]]) -> None:
    """Wrap the counterexample replay so that every replay's time and outcome is recorded."""
    replay = simulate_module.simulate_counterexample

    def timed(scenario: Scenario, cex: Counterexample, **kwargs: Any) -> dict[str, Any]:
        start = time.perf_counter()
        sim = replay(scenario, cex, **kwargs)
        replays.append((time.perf_counter() - start, sim["outcome"]))
        return sim

    simulate_module.simulate_counterexample = timed  # certify imports it from there on use


def main(count: int = DEFAULT_COUNT, seed: int = DEFAULT_SEED) -> None:
    rng = np.random.default_rng(seed)
    warm = np.random.default_rng(seed + 1)
    seen: set[LawKind] = set()
    while len(seen) < len(set(LAWS)):  # code generation of every law before the clock
        scenario = random_scenario(warm)
        if scenario.law.kind not in seen:
            seen.add(scenario.law.kind)
            certify(scenario)
    replays: list[tuple[float, str]] = []
    _counting_replays(replays)
    runs = []
    for i in range(count):
        scenario = random_scenario(rng)
        start = time.perf_counter()
        cert = certify(scenario)
        seconds = time.perf_counter() - start
        sim = (cert.counterexample.simulation or {}) if cert.counterexample else {}
        runs.append((seconds, i, scenario.law.kind.value, cert.verdict.value, sim.get("outcome")))
    times = np.array([r[0] for r in runs])
    print(f"{count} random --no-collision certificates (seed {seed}): total {times.sum():.1f} s")
    quantiles = (0.5, 0.9, 0.99, 1.0)
    print("  all: " + ", ".join(f"q{q:g} {np.quantile(times, q):.3f} s" for q in quantiles))
    for law in sorted({r[2] for r in runs}):
        t = np.array([r[0] for r in runs if r[2] == law])
        print(f"  {law}: n {t.size}, median {np.median(t):.3f} s, max {t.max():.3f} s")
    print("  verdicts: " + str(dict(Counter(r[3] for r in runs))))
    print("  replay outcomes: " + str(dict(Counter(r[4] for r in runs if r[4] is not None))))
    slowest_replay = max(replays, default=(0.0, None))
    print(
        f"  every replay ({len(replays)}): "
        + str(dict(Counter(r[1] for r in replays)))
        + f", slowest {slowest_replay[0]:.3f} s ({slowest_replay[1]})"
    )
    print(f"  slowest {SLOWEST}:")
    for seconds, i, law, verdict, outcome in sorted(runs, reverse=True)[:SLOWEST]:
        print(f"    #{i}: {seconds:.3f} s, {law}, {verdict}, replay {outcome}")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
