"""Missions with a sampled follower (issue 11): the replay as the robot runs, the plan, files.

The replay's held commands are checked against the independent law of :mod:`sampled_loop`
(typed in from the paper) at the replayed state of each sample.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from sampled_loop import law, polar
from test_mission_budget import hall_map
from test_sampled_data import loop_of, run_cli
from viscert.invariance.certificate import Verdict
from viscert.mission.sampled_replay import NOISE_SEED, SampledMission
from viscert.mission.simulation import simulate_mission
from viscert.mission.tune import check_mission
from viscert.models.cellmap import CellMap
from viscert.models.map_format import default_map_text
from viscert.models.numeric import leader_frame
from viscert.models.parameters import DEG, Gains, TimeModel
from viscert.report.params_files import dumps_ros_yaml, ros_parameters

#: A short hall: a sampled replay of it takes about a second.
HALL = 12.0
T_S, TAU = 0.05, 0.02
#: Agreement of the replay's held command with the independent law (float rounding only).
COMMAND_RTOL = 1e-9


def sampled_hall(**time: float) -> CellMap:
    cellmap = hall_map(HALL)
    scenario = dataclasses.replace(cellmap.scenario, time=TimeModel(**time))
    return dataclasses.replace(cellmap, scenario=scenario)


def _relative(trace: object) -> tuple[np.ndarray, ...]:
    L, F = trace.leader, trace.follower  # type: ignore[attr-defined]
    x, y, beta = leader_frame()(L[:, 0], L[:, 1], L[:, 2], F[:, 0], F[:, 1], F[:, 2])
    return np.asarray(x), np.asarray(y), np.asarray(beta)


def test_the_replay_holds_the_law_of_the_last_delivered_sample() -> None:
    """Recorded every T_S: the command in effect at t_{k+1} is the law at the state of t_k
    (its command arrived at t_k + TAU < t_{k+1}; the next one arrives at t_{k+1} + TAU)."""
    cellmap = sampled_hall(sample_period=T_S, latency=TAU)
    trace = simulate_mission(cellmap, cellmap.scenario, R_L={}, sample_dt=T_S)
    assert trace.reached_goal, trace.outcome_reason
    grid = np.isclose(trace.t / T_S, np.round(trace.t / T_S), rtol=0.0, atol=1e-6)
    t, u, w = trace.t[grid], trace.follower_inputs[grid, 0], trace.follower_inputs[grid, 1]
    rho, phi = polar(*(c[grid] for c in _relative(trace)))
    u_law, w_law = law(loop_of(cellmap.scenario), rho, phi)
    assert t.size > 100 and np.allclose(np.diff(t), T_S, atol=1e-6)
    np.testing.assert_allclose(u[1:], u_law[:-1], rtol=COMMAND_RTOL, atol=1e-12)
    np.testing.assert_allclose(w[1:], w_law[:-1], rtol=COMMAND_RTOL, atol=1e-12)
    # and it is *not* the continuous-time command at the current state (the hold lags)
    assert np.max(np.abs(w[1:] - w_law[1:])) > 1e-6
    assert any("sampled follower" in e for e in trace.events)


def test_the_replay_noise_is_bounded_seeded_and_deterministic() -> None:
    e_phi = 0.5 * DEG
    cellmap = sampled_hall(sample_period=T_S, bearing_noise=e_phi, range_noise=0.01)
    first = simulate_mission(cellmap, cellmap.scenario, R_L={}, sample_dt=T_S)
    again = simulate_mission(cellmap, cellmap.scenario, R_L={}, sample_dt=T_S)
    np.testing.assert_array_equal(first.follower_inputs, again.follower_inputs)
    grid = np.isclose(first.t / T_S, np.round(first.t / T_S), rtol=0.0, atol=1e-6)
    rho, phi = polar(*(c[grid] for c in _relative(first)))
    k2 = cellmap.scenario.gains.k2
    w_exact = law(loop_of(cellmap.scenario), rho, phi)[1]
    w_held = first.follower_inputs[grid, 1]  # no latency: the sample's own command
    error = np.abs(w_held - w_exact) / k2
    assert error.max() <= e_phi * (1 + 1e-9)  # bounded by E_PHI (w_F = k2 phi_m)
    assert error.max() > 0.5 * e_phi  # and the noise is really there
    assert f"seed {NOISE_SEED}" in first.events[-1]
    assert SampledMission  # the class the replay uses for a non-zero time model


def test_check_mission_with_a_slow_time_model_is_unknown_for_the_tubes_only() -> None:
    """T_S = 0.05 s, TAU = 0.02 s: the sampled tube is built but too wide for the walls."""
    cellmap = sampled_hall(sample_period=T_S, latency=TAU, bearing_noise=0.5 * DEG)
    plan = check_mission(cellmap, gains=Gains(0.95, 1.9), R_L={})
    proofs = {p.name: p for p in plan.proofs}
    assert all(c.verdict is Verdict.CERTIFIED for c in plan.cells)
    assert all("sampled_data" in c.certificate.extra for c in plan.cells)  # sampled proofs
    assert proofs["actuators"].status == "certified"  # over the noisy measured states
    assert proofs["replay"].status == "certified"
    assert plan.verdict is Verdict.UNKNOWN and proofs["tubes"].status == "unknown"
    assert "not proved by the tubes" in proofs["tubes"].detail
    assert "follower wall clearance" in proofs["tubes"].detail
    assert "over K + noise" in proofs["actuators"].detail
    params = ros_parameters(plan)
    assert params["sample_period_s"] == T_S and params["latency_s"] == TAU
    assert params["bearing_noise_rad"] == pytest.approx(0.5 * DEG, rel=1e-15)
    assert "sample_period_s: 0.05" in dumps_ros_yaml(params)


def test_check_mission_cli_with_time_flags_writes_the_time_model(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """The built-in map with the CLI's time flags: sampled gains, files naming the model."""
    text = default_map_text()
    assert "[follower]" in text
    code, out, err = run_cli(
        capsys,
        "check-mission",
        "--k1", "0.95", "--k2", "1.9", "--R-L", "3.2",
        "--sample-period", "0.05", "--latency", "0.02",
        "--follower-offset", "0.5",
        "--out", str(tmp_path), "--json",
    )  # fmt: skip
    assert code == 3, err
    data = json.loads(out)
    assert data["time_model"]["sample_period_s"] == 0.05
    assert data["time_model"]["latency_s"] == 0.02
    assert all(c["arithmetic"].startswith("sampled-data argument") for c in data["cells"])
    assert data["proofs"]["tubes"]["status"] == "unknown"
    yaml = (tmp_path / "certified_params.yaml").read_text()
    assert "    sample_period_s: 0.05\n" in yaml and "    latency_s: 0.02\n" in yaml


def test_tune_map_with_a_time_model_chooses_sampled_certified_gains() -> None:
    from viscert.mission.tune import tune_mission

    cellmap = sampled_hall(sample_period=T_S, latency=TAU)
    plan = tune_mission(cellmap)
    assert all(c.verdict is Verdict.CERTIFIED for c in plan.cells)
    assert all(c.certificate.scenario.time == cellmap.scenario.time for c in plan.cells)
    assert all(c.region is None for c in plan.cells)  # no convex region for a sampled cell
    tubes = next(p for p in plan.proofs if p.name == "tubes")
    # The gains tune chooses keep the sampled tube narrow enough: the plan is certified.
    assert plan.verdict is Verdict.CERTIFIED and tubes.status == "certified", plan.reason
    assert "sampled follower" in plan.eps_r_reason and plan.eps_r is None
    assert plan.replay["reached_goal"] is True and plan.trace.max_h < 0.0


def test_check_mission_with_a_fast_time_model_is_certified_by_the_sampled_tube() -> None:
    """T_S = 0.02 s, TAU = 0.01 s and noise: every proof holds, the tubes' too (the follower
    tube of :mod:`viscert.mission.sampled_tube`), and the replay stays inside it."""
    time = {"sample_period": 0.02, "latency": 0.01, "range_noise": 0.01}
    cellmap = sampled_hall(**time, bearing_noise=0.25 * DEG)
    plan = check_mission(cellmap, gains=Gains(0.95, 1.9), R_L={})
    proofs = {p.name: p for p in plan.proofs}
    assert plan.verdict is Verdict.CERTIFIED, plan.reason
    assert proofs["tubes"].status == "certified"
    assert all("sampled_data" in c.certificate.extra for c in plan.cells)
    assert plan.trace.max_h < 0.0


# ------------------------------------------------------------------ the commands that refuse it
@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (("reach", "--law", "los-measured", "--sample-period", "0.05"), "sample_period"),
        (("reach", "--law", "los-measured", "--latency", "0.01"), "latency"),
        (
            ("falsify", "--law", "los-measured", "--bearing-noise-deg", "1", "--from", "1,0,0"),
            "bearing_noise_deg",
        ),
        (("chain", "--n", "3", "--range-noise", "0.01"), "range_noise"),
    ],
)
def test_commands_without_a_sampled_proof_refuse_the_time_model(
    capsys: pytest.CaptureFixture[str], argv: tuple[str, ...], field: str
) -> None:
    """reach and falsify integrate the continuous-time law; chain hands down bounds proved
    over K: exit 2, nothing on stdout, the field named, the reason given."""
    code, out, err = run_cli(capsys, *argv)
    assert code == 2 and out == "", err
    assert field in err and ("continuous-time" in err or "noisy measured states" in err)
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("flag", "value", "field"),
    [
        ("--latency", "-1", "latency: got -1"),
        ("--sample-period", "nan", "sample_period"),
        ("--bearing-noise-deg", "inf", "bearing_noise_deg"),
    ],
)
def test_check_mission_bad_time_values_exit_2_and_write_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, flag: str, value: str, field: str
) -> None:
    argv = ("check-mission", "--k1", "0.95", "--k2", "1.9", "--R-L", "3.2", flag, value)
    code, out, err = run_cli(capsys, *argv, "--out", str(tmp_path / "out"))
    assert code == 2 and out == "" and field in err, err
    assert not (tmp_path / "out").exists()
