"""Tuning, actuator limits and the ultimate set, each against an independent check."""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np
import pytest
from paper_law import paper_scenario
from viscert.cli.main import main
from viscert.gains.region import GainRegion
from viscert.gains.tuning import tune
from viscert.invariance.certificate import Verdict
from viscert.invariance.ultimate import certify_ultimate, paper_eps_r
from viscert.models.errors import ParameterError
from viscert.models.numeric import follower_inputs, polar_to_cartesian, scenario_vector
from viscert.models.parameters import FollowerLaw, Gains, LawKind, default_scenario

U_FM = 3.0
W_FM = 3.0
#: Dense check of the actuator limits: points per coordinate of K.
DENSE = 40
#: The certified e_u may exceed the closed form by the search's first inflation
#: (viscert.invariance.ultimate.INFLATIONS: 1.1 on e_u, after 1.02 on phi_u) and no more.
E_U_RTOL = 0.15


@pytest.fixture(scope="module")
def tuned():
    """The tuner on the paper's law: the oracles below (eps_r, phidot) are its closed forms."""
    return tune(paper_scenario(), u_FM=U_FM, w_FM=W_FM)


def test_tuned_gains_are_certified(tuned) -> None:
    assert tuned.certificate.verdict is Verdict.CERTIFIED
    assert tuned.margin < 0.0
    assert all(f.verdict is Verdict.CERTIFIED for f in tuned.actuators)
    assert len(tuned.actuators) == 4


def test_tuned_gains_meet_the_actuator_limits_densely(tuned) -> None:
    """Independent of the tuner's own cuts: the Cartesian law on a dense grid of K."""
    sc = dataclasses.replace(paper_scenario(), gains=Gains(tuned.k1, tuned.k2))
    D, alpha = sc.sensor.front_distance, sc.sensor.alpha
    frac, theta, phi = np.meshgrid(
        np.linspace(0, 1, DENSE),
        np.linspace(-np.pi, np.pi, DENSE),
        np.linspace(-alpha, alpha, DENSE),
    )
    rho = 2 * sc.formation.r_0 + frac * (D / np.cos(phi) - 2 * sc.formation.r_0)
    x, y, beta = polar_to_cartesian(rho, theta, phi)
    worst_u = worst_w = 0.0
    for u_L in (-sc.leader.u_LM, sc.leader.u_LM):
        for w_L in (-sc.leader.w_LM, sc.leader.w_LM):
            u_F, w_F = follower_inputs(LawKind.LOS)(x, y, beta, u_L, w_L, *scenario_vector(sc))
            worst_u = max(worst_u, float(np.max(np.abs(u_F))))
            worst_w = max(worst_w, float(np.max(np.abs(w_F))))
    assert worst_u <= U_FM
    assert worst_w <= W_FM


def test_eps_r_matches_the_closed_form_and_not_the_paper(tuned) -> None:
    sc = paper_scenario()
    phi_u = sc.leader.w_LM / tuned.k2
    exact = sc.leader.u_LM * (1 - math.cos(phi_u)) / (tuned.k1 * math.cos(phi_u))
    assert tuned.ultimate is not None and tuned.ultimate.verdict is Verdict.CERTIFIED
    assert exact <= tuned.eps_r <= exact * (1 + E_U_RTOL)
    assert tuned.ultimate.eps_r_paper == pytest.approx(
        paper_eps_r(dataclasses.replace(sc, gains=Gains(tuned.k1, tuned.k2)))
    )


def test_ultimate_box_is_invariant_in_simulation(tuned) -> None:
    """Start on the faces of U, play random bang-bang leader inputs: stay in U."""
    from viscert.models.numeric import closed_loop_rhs

    sc = dataclasses.replace(paper_scenario(), gains=Gains(tuned.k1, tuned.k2))
    u = tuned.ultimate
    rhs = closed_loop_rhs(LawKind.LOS)
    vec = scenario_vector(sc)
    rng = np.random.default_rng(5)
    r_d, dt = sc.formation.r_d, 1e-3
    for _ in range(6):
        phi0 = rng.choice([-1, 1]) * u.phi_u
        rho0 = r_d + rng.uniform(-u.e_u, u.e_u)
        theta0 = rng.uniform(-np.pi, np.pi)
        # polar_to_cartesian broadcasts scalars, though annotated for arrays only
        q = np.array(polar_to_cartesian(rho0, theta0, phi0), dtype=float)  # pyright: ignore[reportArgumentType]
        for step in range(3000):
            if step % 200 == 0:
                u_L = rng.choice([-1, 1]) * sc.leader.u_LM
                w_L = rng.choice([-1, 1]) * sc.leader.w_LM
            q = q + dt * np.array([float(v) for v in rhs(*q, u_L, w_L, *vec)])
            rho = math.hypot(q[0], q[1])
            bearing = math.remainder(math.atan2(-q[1], -q[0]) - q[2], 2 * math.pi)
            assert abs(rho - r_d) <= u.e_u + 1e-6
            assert abs(bearing) <= u.phi_u + 1e-6


def test_fixed_law_has_no_ultimate_set_template() -> None:
    sc = dataclasses.replace(default_scenario(), law=FollowerLaw(LawKind.FIXED, 0.1))
    result = certify_ultimate(sc)
    assert result.verdict is Verdict.UNKNOWN and "fixed" in result.reason


def test_too_tight_actuator_limit_is_named() -> None:
    with pytest.raises(ParameterError, match=r"actuator limit \|u_F\|"):
        tune(default_scenario(), u_FM=0.6)


def test_cli_tune_json_and_plot(capsys, tmp_path) -> None:
    plot = tmp_path / "tuned"
    args = ["tune", "--u-fm", str(U_FM), "--w-fm", str(W_FM), "--json", "--plot", str(plot)]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"k1", "k2", "margin", "eps_r", "certificate"} <= set(out)
    assert out["certificate"]["verdict"] == "certified"
    assert (tmp_path / "tuned.png").stat().st_size > 0
    assert (tmp_path / "tuned.svg").stat().st_size > 0


def test_cli_tune_no_gains_exits_2(capsys) -> None:
    assert main(["tune", "--u-fm", "0.6"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "actuator limit |u_F|" in captured.err and len(captured.err.strip().splitlines()) == 1


def test_cli_region_json_and_plot(capsys, tmp_path) -> None:
    plot = tmp_path / "region"
    assert main(["region", "--k2", "2", "--json", "--plot", str(plot)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"k2_min", "vertices", "halfplanes", "k1_min"} <= set(out)
    assert (tmp_path / "region.png").stat().st_size > 0
    assert (tmp_path / "region.svg").stat().st_size > 0


def test_cli_region_empty_exits_2(capsys) -> None:
    assert main(["region", "--k2-max", "0.3", "--k1-max", "5"]) == 2
    captured = capsys.readouterr()
    assert "side" in captured.err and captured.out == ""


def test_cli_region_bad_box_exits_2(capsys) -> None:
    assert main(["region", "--k1-max", "-1"]) == 2
    assert "k1_max" in capsys.readouterr().err


def _triangle_region(**extra: Any) -> GainRegion:
    """A hand-made region (a triangle in the box 5 x 5) for the figure tests."""
    return GainRegion(
        vertices=((1.0, 1.0), (4.0, 1.0), (4.0, 4.0)),
        halfplanes=(),
        k2_min=1.0,
        k2_min_lower=0.9,
        k1_min=None,
        k1_min_lower=None,
        k2_query=None,
        box=(5.0, 5.0),
        points=(),
        empty_reason="",
        rounds=0,
        cuts=0,
        seconds=0.0,
        **extra,
    )


def test_region_figure_is_byte_reproducible(tmp_path) -> None:
    from viscert.report.region_figure import plot_region

    region = _triangle_region(outer=((0.5, 0.9), (5.0, 0.9), (5.0, 5.0)))
    first = plot_region(region, tmp_path / "a", chosen=(2.0, 2.0))
    second = plot_region(region, tmp_path / "b", chosen=(2.0, 2.0))
    assert first[1].read_bytes() == second[1].read_bytes()


#: Relative accuracy of the LP solution on an active cut (Clarabel's tolerance, generous).
LP_RTOL = 1e-6


def test_tuned_gains_keep_the_stated_margin_from_the_speed_limit(tuned) -> None:
    """Closed form: max over K of |u_F| = k1 max(L_s - r_d, r_d - 2 r_0) + u_LM (the far
    corner). The tuner keeps LIMIT_MARGIN from u_FM, so the proof is not a float tie."""
    from viscert.gains.tuning import LIMIT_MARGIN

    sc = default_scenario()
    reach = max(sc.sensor.L_s - sc.formation.r_d, sc.formation.r_d - 2 * sc.formation.r_0)
    peak = tuned.k1 * reach + sc.leader.u_LM
    assert tuned.limit_margin == LIMIT_MARGIN > 0.0
    assert peak <= (1.0 - LIMIT_MARGIN) * U_FM * (1.0 + LP_RTOL)
    plus_u = next(f for f in tuned.actuators if f.name.startswith("+u_F"))
    assert plus_u.verdict is Verdict.CERTIFIED
    assert plus_u.margin >= peak - U_FM  # a proved upper bound of max(u_F - u_FM)


def test_cut_edges_keep_only_the_limit_line() -> None:
    from viscert.report.region_figure import cut_edges

    allowed = [(0.0, 0.0), (1.0, 0.0), (1.0, 5.0), (0.0, 5.0)]  # k1 <= 1 in the box 5 x 5
    assert cut_edges(allowed, (5.0, 5.0)) == [((1.0, 0.0), (1.0, 5.0))]
    assert cut_edges([(0.0, 0.0), (5.0, 0.0), (5.0, 5.0), (0.0, 5.0)], (5.0, 5.0)) == []


def test_region_figure_draws_the_limits_deterministically(tmp_path) -> None:
    from viscert.report.region_figure import plot_region

    region = _triangle_region()
    limits = (("actuator limit |u_F| <= 3", ((0.0, 0.0), (3.0, 0.0), (3.0, 5.0), (0.0, 5.0))),)
    first = plot_region(region, tmp_path / "a", chosen=(2.0, 2.0), limits=limits)
    second = plot_region(region, tmp_path / "b", chosen=(2.0, 2.0), limits=limits)
    svg = first[1].read_bytes()
    assert svg == second[1].read_bytes()
    assert b"limit: actuator limit" in svg
    plain = plot_region(region, tmp_path / "c", chosen=(2.0, 2.0))
    assert b"limit: actuator limit" not in plain[1].read_bytes()
