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


def test_noisy_turn_rate_limits_cover_a_footprint_wider_than_the_cone() -> None:
    """With a footprint the measured bearings reach its own widest bearing (the off-centre
    sector: alpha + 10 deg), not the paper's alpha: a w_F limit between k2 (alpha + E_PHI)
    and k2 (widest + E_PHI) must not be proved (the dense independent law exceeds it)."""
    import tomllib
    from pathlib import Path

    from viscert.gains.sampled_tuning import prove_sampled_actuator_limits
    from viscert.models.footprint import Footprint
    from viscert.models.parameters import DEG, TimeModel

    data = Path(__file__).resolve().parents[1] / "models/data/footprint_sector_offset.toml"
    vertices = tuple(tuple(v) for v in tomllib.loads(data.read_text())["vertices"])
    footprint = Footprint(vertices)  # type: ignore[arg-type]
    noise = TimeModel(sample_period=0.02, bearing_noise=1.0 * DEG)
    scenario = dataclasses.replace(MEASURED, footprint=footprint, time=noise)
    widest = max(abs(np.arctan2(y, x)) for x, y in vertices if (x, y) != (0.0, 0.0))
    k2, alpha = scenario.gains.k2, scenario.sensor.alpha
    assert widest > alpha + 5 * DEG  # the sector does reach past the paper's cone
    limit = k2 * (0.5 * (alpha + widest) + noise.bearing_noise)
    rng = np.random.default_rng(7)
    side = rng.uniform(0.3, 3.0, 2000)  # states on the footprint's widest ray, inside it
    x, y = vertices[-1]
    phi = np.full(side.size, np.arctan2(y, x)) + noise.bearing_noise
    w_F = law(loop_of(scenario), side, phi)[1]
    assert np.abs(w_F).max() > limit  # the law at a measured state exceeds the limit
    results = prove_sampled_actuator_limits(scenario, None, limit)
    assert results and all(f.verdict is not Verdict.CERTIFIED for f in results if "+" in f.name)


@pytest.mark.parametrize("change", ["no collision", "footprint"])
def test_the_ultimate_set_is_not_claimed_outside_the_k_its_shells_cover(change: str) -> None:
    """The attraction shells fill the paper's K with its collision face: without the face
    (K reaches rho = 0) or with a footprint (another K) the ultimate set is not certified."""
    from viscert.invariance.ultimate import certify_ultimate
    from viscert.models.footprint import Footprint

    base = MEASURED
    assert certify_ultimate(base).verdict is Verdict.CERTIFIED  # the case the shells cover
    if change == "no collision":
        other = dataclasses.replace(base, include_collision=False)
    else:
        square = ((0.5, -0.4), (3.0, -1.2), (3.0, 1.2), (0.5, 0.4))
        other = dataclasses.replace(base, footprint=Footprint(square))
    result = certify_ultimate(other)
    assert result.verdict is Verdict.UNKNOWN and "collision face only" in result.reason
