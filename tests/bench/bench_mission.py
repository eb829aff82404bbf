"""Benchmark of the mission proofs (issue 6) against the replay they accompany.

Baseline: one closed-loop replay of the built-in corridor (``simulate_mission``, DOP853 with
events). Measured beside it: the proved leader tube (:mod:`viscert.mission.leader_tube`), the
follower tube over the whole mission (:func:`viscert.mission.turns.follower_tube`) and the
whole-mission clearance check (:mod:`viscert.mission.clearance`), each after code generation.
"""

from __future__ import annotations

import dataclasses
import time

from viscert.models.map_format import default_map
from viscert.models.parameters import Gains

#: Gains and corner radius of the benchmark (the built-in plan's, rounded).
GAINS, RADII = Gains(1.0, 1.14592), {0: 3.42}


def benchmark() -> dict[str, float]:
    """Seconds of the replay, the two tubes and the clearance check, and their ratios."""
    from viscert.mission.clearance import prove_clearance
    from viscert.mission.leader_tube import leader_tube
    from viscert.mission.simulation import simulate_mission
    from viscert.mission.tune import LEADER_MARGIN, SAMPLE_DT
    from viscert.mission.turns import follower_tube, prove_offsets

    cellmap = default_map()
    scenario = dataclasses.replace(cellmap.scenario, gains=GAINS)
    simulate_mission(cellmap, scenario, R_L=RADII, sample_dt=SAMPLE_DT)  # warm up codegen
    leader_tube(cellmap, RADII)
    start = time.perf_counter()
    trace = simulate_mission(cellmap, scenario, R_L=RADII, sample_dt=SAMPLE_DT)
    replay_s = time.perf_counter() - start
    start = time.perf_counter()
    tube = leader_tube(cellmap, RADII)
    tube_s = time.perf_counter() - start
    start = time.perf_counter()
    follower = follower_tube(cellmap, scenario, trace, margin=LEADER_MARGIN, leader=tube)
    follower_s = time.perf_counter() - start
    proofs = prove_offsets(cellmap, follower)
    prove_clearance(cellmap, scenario, tube, follower.tube)  # warm up code generation
    start = time.perf_counter()
    clearance = prove_clearance(cellmap, scenario, tube, follower.tube)
    clearance_s = time.perf_counter() - start
    return {
        "replay_s": replay_s,
        "leader_tube_s": tube_s,
        "follower_tube_s": follower_s,
        "clearance_check_s": clearance_s,
        "ratio_leader_tube_over_replay": tube_s / replay_s,
        "ratio_follower_tube_over_replay": follower_s / replay_s,
        "ratio_clearance_over_replay": clearance_s / replay_s,
        "proved_offset_m": proofs[0].value or float("nan"),
        "proved_follower_clearance_m": clearance.follower_clearance,
        "replay_duration_s": float(trace.t[-1]),
    }
