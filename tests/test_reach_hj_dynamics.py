"""The hand-written closed loop of the hj_reachability benchmark equals viscert's."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
from test_reach_family import formation_k15
from viscert.models.numeric import closed_loop_rhs, constraint_values, scenario_vector

#: Agreement of the two forms (both float64, different expression trees).
RHS_ATOL = 1e-9


def _bench():
    path = Path(__file__).parent / "bench" / "bench_reach_hj.py"
    spec = importlib.util.spec_from_file_location("bench_reach_hj", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_hj_benchmark_dynamics_match_the_generated_closed_loop() -> None:
    bench = _bench()
    scenario = formation_k15()
    params = scenario_vector(scenario)
    rng = np.random.default_rng(8)
    n = 2000
    rho = rng.uniform(0.6, 5.0, n)
    theta, beta = rng.uniform(-math.pi, math.pi, (2, n))
    x, y = rho * np.cos(theta), rho * np.sin(theta)
    u, w = rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n)
    ours = np.array(
        np.broadcast_arrays(*closed_loop_rhs(scenario.law.kind)(x, y, beta, u, w, *params))
    )
    theirs = np.array(bench.closed_loop(np, x, y, beta, u, w, k1=1.5, k2=2.0, r_d=2.0, u_LM=1.0))
    np.testing.assert_allclose(theirs, ours, rtol=RHS_ATOL, atol=RHS_ATOL)
    h_ours = np.array(constraint_values()(x, y, beta, *params))
    h_theirs = np.array(
        bench.constraints(np, x, y, beta, alpha=math.radians(30), L_s=5.0, r_0=0.25)
    )
    np.testing.assert_allclose(h_theirs, h_ours, rtol=RHS_ATOL, atol=RHS_ATOL)
