"""Sampled-data certificate: speed, and how close the certified max T_S is to a real loss.

Figures (issue 11): a sampled certificate of the default formation (goal < 1 s, after code
generation), ``--max-sample-period`` (goal < 10 s), and for three scenarios the certified
``max_sample_period`` next to the smallest T_S at which the independent simulation of
``tests/sampled_loop.py`` (greedy worst leader, worst-sign noise) loses L, scanned upwards
by a factor SCAN_FACTOR; and the built-in mission replayed in continuous time and as the robot
runs it (``--replay``: those figures alone). Run: ``cd tests/bench && python bench_sampled.py``.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from sampled_loop import Loop, boundary_starts, simulate
from viscert.invariance.certify import certify
from viscert.invariance.sampled_search import largest_certified
from viscert.models.parameters import (
    DEG,
    FollowerLaw,
    Gains,
    LawKind,
    Scenario,
    TimeModel,
    default_scenario,
)

#: The scan of the simulated loss starts at the certified value and grows by this factor.
SCAN_FACTOR = 1.15
#: Starts per scanned T_S and the simulated horizon [s] (at least HORIZON_PERIODS periods).
STARTS = 200
HORIZON = 6.0
HORIZON_PERIODS = 20
#: (k1, k2, TAU [s], E_R [m], E_PHI [deg]) of the three recorded scenarios (los-measured).
SCENARIOS = [
    (1.0, 2.0, 0.0, 0.0, 0.0),
    (1.5, 2.5, 0.01, 0.005, 0.2),
    (2.0, 3.0, 0.0, 0.02, 0.5),
]


def scenario_of(k1: float, k2: float, tau: float, e_r: float, e_phi_deg: float) -> Scenario:
    base = dataclasses.replace(
        default_scenario(), gains=Gains(k1, k2), law=FollowerLaw(LawKind.LOS_MEASURED)
    )
    time_model = TimeModel(latency=tau, range_noise=e_r, bearing_noise=e_phi_deg * DEG)
    return dataclasses.replace(base, time=time_model)


def loop_of(sc: Scenario, t_s: float) -> Loop:
    t = sc.time
    return Loop(
        alpha=sc.sensor.alpha,
        L_s=sc.sensor.L_s,
        r_0=sc.formation.r_0,
        r_d=sc.formation.r_d,
        u_LM=sc.leader.u_LM,
        w_LM=sc.leader.w_LM,
        k1=sc.gains.k1,
        k2=sc.gains.k2,
        T_S=t_s,
        tau=t.latency,
        e_r=t.range_noise,
        e_phi=t.bearing_noise,
    )


def smallest_loss(sc: Scenario, start: float, *, limit: float = 20.0) -> float | None:
    """The first T_S of the upward scan at which the simulation leaves K (None: none)."""
    t_s = start
    while t_s <= limit:
        loop = loop_of(sc, t_s)
        worst = simulate(
            loop,
            boundary_starts(loop, STARTS, 1e-4, seed=0),
            horizon=max(HORIZON, HORIZON_PERIODS * t_s),
        )
        if np.max(worst) > 1e-6:
            return t_s
        t_s *= SCAN_FACTOR
    return None


def replay_times() -> dict[str, object]:
    """The built-in mission replayed in continuous time and as the robot runs it (T_S 0.05 s,
    TAU 0.02 s, 0.5 deg): the sampled replay integrates between command changes."""
    from viscert.mission.simulation import simulate_mission
    from viscert.mission.turns import corners
    from viscert.models.map_format import default_map

    cellmap = default_map()
    radii = dict.fromkeys(corners(cellmap), 3.2)
    out: dict[str, object] = {}
    seconds = []
    for name, time_model in (
        ("continuous-time", TimeModel()),
        ("sampled", TimeModel(sample_period=0.05, latency=0.02, bearing_noise=0.5 * DEG)),
    ):
        sc = dataclasses.replace(cellmap.scenario, time=time_model)
        start = time.perf_counter()
        trace = simulate_mission(cellmap, sc, R_L=radii, sample_dt=0.01)
        seconds.append(time.perf_counter() - start)
        out[f"mission replay, {name} [s]"] = seconds[-1]
        out[f"  max h_k ({name})"] = trace.max_h
    out["  sampled / continuous-time replay"] = seconds[1] / seconds[0]
    return out


def benchmark() -> dict[str, object]:
    out: dict[str, object] = {}
    measured = scenario_of(1.0, 2.0, 0.0, 0.0, 0.0)
    sampled = dataclasses.replace(measured, time=TimeModel(sample_period=0.02))
    certify(sampled, method="interval")  # generate the code before timing
    start = time.perf_counter()
    verdict = certify(sampled, method="interval").verdict.value
    out["sampled certificate (los-measured 1, 2; T_S 0.02 s) [s]"] = time.perf_counter() - start
    out["  verdict (los-measured 1, 2)"] = verdict
    default = dataclasses.replace(default_scenario(), time=TimeModel(sample_period=0.02))
    certify(default, method="interval")
    start = time.perf_counter()
    verdict = certify(default, method="interval").verdict.value
    out["sampled certificate (default formation, T_S 0.02 s) [s]"] = time.perf_counter() - start
    out["  verdict (default formation)"] = verdict
    start = time.perf_counter()
    largest_certified(measured, "sample_period")
    out["max_sample_period search (los-measured 1, 2) [s]"] = time.perf_counter() - start
    out.update(replay_times())
    for case in SCENARIOS:
        sc = scenario_of(*case)
        found = largest_certified(sc, "sample_period")
        if found.value is None:
            out[f"scenario {case}"] = "not certified at T_S = 0"
            continue
        loss = smallest_loss(sc, found.value)
        ratio = "n/a" if loss is None else f"{loss / found.value:.1f}"
        out[f"scenario {case}"] = (
            f"certified max T_S {found.value:.4g} s, simulated loss from T_S {loss} s, "
            f"ratio {ratio}"
        )
    return out


if __name__ == "__main__":
    if sys.argv[1:] == ["--replay"]:  # the replay figures alone
        for key, value in replay_times().items():
            print(f"  {key}: {value}")
        raise SystemExit(0)
    for key, value in benchmark().items():
        print(f"  {key}: {value}")
