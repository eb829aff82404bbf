"""The actuator proofs cover all of K: without the collision face K reaches down to rho = 0.

The region of the proofs of |u_F| <= u_FM, |w_F| <= w_FM (and of the bounds a convoy link
hands down) once started at rho = 2 r_0 whatever the scenario, so with ``--no-collision`` a
limit could be certified that the follower exceeds close to its leader. The independent law
of :mod:`sampled_loop`, evaluated densely over K, is the judge.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from sampled_loop import law
from test_sampled_data import MEASURED, loop_of
from viscert.gains.tuning import prove_actuator_limits
from viscert.invariance.certificate import Verdict
from viscert.models.parameters import Scenario

#: Random states of K for the dense evaluation.
DENSE = 200_000


def _dense_u_F(scenario: Scenario, seed: int) -> np.ndarray:
    """u_F of the independent law at random states of K (rho from 0 without collision)."""
    rng = np.random.default_rng(seed)
    a, L_s = scenario.sensor.alpha, scenario.sensor.L_s
    rho_lo = 2 * scenario.formation.r_0 if scenario.include_collision else 0.0
    phi = rng.uniform(-a, a, DENSE)
    rho = rng.uniform(rho_lo, L_s, DENSE)
    keep = (rho > 0.0) & (rho <= L_s * np.cos(a) / np.cos(phi))
    return law(loop_of(scenario), rho[keep], phi[keep])[0]


@pytest.mark.parametrize("collision", [True, False])
def test_the_reverse_speed_limit_is_proved_only_where_it_holds(collision: bool) -> None:
    """-u_F = k1 (r_d - rho) + u_LM is largest at the smallest rho of K: 2 r_0 with the
    collision face, 0 without. A limit between the two is proved with the face and must
    not be without it (the dense evaluation exceeds it there)."""
    scenario = dataclasses.replace(MEASURED, include_collision=collision)
    k1, r_d, r_0 = scenario.gains.k1, scenario.formation.r_d, scenario.formation.r_0
    u_LM = scenario.leader.u_LM
    limit = k1 * (r_d - r_0) + u_LM  # between k1 (r_d - 2 r_0) + u_LM and k1 r_d + u_LM
    (reverse,) = (f for f in prove_actuator_limits(scenario, limit, None) if f.name[0] == "-")
    exceeded = bool((-_dense_u_F(scenario, seed=5)).max() > limit)
    assert exceeded is not collision  # the two cases differ as the closed form says
    if exceeded:
        assert reverse.verdict is not Verdict.CERTIFIED, reverse.note
    else:
        assert reverse.verdict is Verdict.CERTIFIED, reverse.note
