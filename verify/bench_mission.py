"""Benchmark of the mission proofs (issue 6) against the replay they accompany.

Baseline: one closed-loop replay of the built-in corridor (``simulate_mission``, DOP853 with
events). Measured beside it: the proved leader tube (:mod:`verify.leader_reach`) and the
follower-offset tube (:func:`verify.turn_plan.prove_offsets`), each after code generation.
"""

from __future__ import annotations

import dataclasses
import time

from models.cellmap import default_map
from models.parameters import Gains

#: Gains and corner radius of the benchmark (the built-in plan's, rounded).
GAINS, RADII = Gains(1.0, 1.14592), {0: 3.42}


def benchmark() -> dict[str, float]:
    """Seconds of the replay, the leader tube and the offset tube, and their ratios."""
    from verify.leader_reach import leader_tube
    from verify.mission import simulate_mission
    from verify.mission_tune import LEADER_MARGIN, SAMPLE_DT
    from verify.turn_plan import prove_offsets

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
    prove_offsets(cellmap, scenario, trace, margin=LEADER_MARGIN, leader=tube)  # warm up
    start = time.perf_counter()
    proofs = prove_offsets(cellmap, scenario, trace, margin=LEADER_MARGIN, leader=tube)
    offset_s = time.perf_counter() - start
    return {
        "replay_s": replay_s,
        "leader_tube_s": tube_s,
        "offset_tube_s": offset_s,
        "ratio_leader_tube_over_replay": tube_s / replay_s,
        "ratio_offset_tube_over_replay": offset_s / replay_s,
        "proved_offset_m": proofs[0].value or float("nan"),
        "replay_duration_s": float(trace.t[-1]),
    }
