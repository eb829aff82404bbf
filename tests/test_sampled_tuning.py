"""``viscert tune`` with a time model: gains certified by the sampled-data argument."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from sampled_loop import Loop, boundary_starts, law, simulate
from test_sampled_data import INSET, LEAVE_TOL, MEASURED, loop_of, run_cli, with_time
from viscert.gains import sampled_region as sampled_region_module
from viscert.gains.polygon import contains
from viscert.gains.sampled_region import sampled_region
from viscert.gains.sampled_tuning import prove_sampled_actuator_limits, tune_sampled
from viscert.invariance.certificate import Verdict
from viscert.invariance.certify import certify
from viscert.models.parameters import DEG, Gains, Scenario, TimeModel


def test_tuned_gains_are_certified_for_the_time_model_and_survive_the_simulation() -> None:
    time_model = TimeModel(sample_period=0.05, bearing_noise=0.5 * DEG)
    scenario = dataclasses.replace(MEASURED, time=time_model)
    result = tune_sampled(scenario, k1_max=20.0, k2_max=20.0, u_FM=3.0)
    assert result.certificate.verdict is Verdict.CERTIFIED
    assert result.certificate.to_json()["time_model"]["sample_period_s"] == 0.05
    assert result.ultimate is None  # the ultimate set is not certified for a sampled loop
    # With noise the actuator limits are proved over the measured states (K + noise).
    assert len(result.actuators) == 2 and all(
        f.verdict is Verdict.CERTIFIED for f in result.actuators
    )
    assert all("(measured)" in f.name for f in result.actuators)
    chosen = dataclasses.replace(scenario, gains=Gains(result.k1, result.k2))
    assert certify(chosen, method="interval").verdict is Verdict.CERTIFIED
    loop: Loop = loop_of(chosen)
    worst = simulate(loop, boundary_starts(loop, 40, INSET, seed=5), horizon=1.0, substeps=5)
    assert np.max(worst) <= LEAVE_TOL


def test_tune_plot_with_a_time_model_draws_the_sampled_proofs(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sampled_region_module, "SAMPLED_GRID", 3)  # a fast figure
    stem = tmp_path / "tuned"
    argv = ("tune", "--law", "los-measured", "--sample-period", "0.05", "--plot", str(stem))
    code, _out, err = run_cli(capsys, *argv, "--k1-max", "4", "--k2-max", "8")
    assert code == 0, err
    assert stem.with_suffix(".png").stat().st_size > 0 and stem.with_suffix(".svg").exists()
    assert "sampled proof: yes" in stem.with_suffix(".svg").read_text()


# ------------------------------------------------------------------ the region with a time model
def test_the_sampled_certified_grid_shrinks_as_the_period_grows() -> None:
    """Each point certified at T_S = 0.06 is certified at 0.02 (the held command set grows
    with T_S), fewer are, all lie in the CT polygon, and one survives the simulation."""
    box = {"k1_max": 4.0, "k2_max": 8.0, "grid": 4}
    slow = sampled_region(with_time(MEASURED, sample_period=0.06), **box)
    fast = sampled_region(with_time(MEASURED, sample_period=0.02), **box)
    assert [p[:2] for p in slow.points] == [p[:2] for p in fast.points]  # the same grid
    assert set(slow.certified) <= set(fast.certified)
    assert 0 < len(slow.certified) < len(fast.certified)
    polygon = np.asarray(slow.continuous.vertices)
    assert all(contains(polygon, np.array(p)) for p in fast.certified)
    chosen = dataclasses.replace(
        with_time(MEASURED, sample_period=0.06), gains=Gains(*slow.certified[0])
    )
    loop = loop_of(chosen)
    worst = simulate(loop, boundary_starts(loop, 40, INSET, seed=9), horizon=1.0, substeps=5)
    assert np.max(worst) <= LEAVE_TOL


def test_region_cli_with_a_time_model(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sampled_region_module, "SAMPLED_GRID", 3)
    argv = ("region", "--law", "los-measured", "--sample-period", "0.05", "--k1-max", "4")
    code, out, err = run_cli(capsys, *argv, "--k2-max", "8", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["time_model"]["sample_period_s"] == 0.05 and data["sampled_grid"] == 3
    assert any(p[2] == "certified" for p in data["sampled_points"])
    assert "not convex" in data["sampled_note"]
    code, out, err = run_cli(capsys, *argv, "--k2", "2")
    assert code == 2 and out == "" and "--k2" in err


# ------------------------------------------------------------------ actuator limits under noise
def _dense_commands(scenario: Scenario, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The independent law at measured states: states of K (rejection-sampled) plus errors at
    random and at the corners of the noise box."""
    rng = np.random.default_rng(seed)
    a, L_s, r_0 = scenario.sensor.alpha, scenario.sensor.L_s, scenario.formation.r_0
    t = scenario.time
    phi = rng.uniform(-a, a, n)
    rho = rng.uniform(2 * r_0, L_s, n)
    keep = rho <= L_s * np.cos(a) / np.cos(phi)
    rho, phi = rho[keep], phi[keep]
    corners = rng.integers(0, 2, (2, rho.size)) * 2.0 - 1.0
    at_corner = rng.random(rho.size) < 0.5
    e_r = np.where(at_corner, corners[0], rng.uniform(-1, 1, rho.size)) * t.range_noise
    e_phi = np.where(at_corner, corners[1], rng.uniform(-1, 1, rho.size)) * t.bearing_noise
    return law(loop_of(scenario), rho + e_r, phi + e_phi)


@pytest.mark.parametrize("k1", [0.9, 1.3])
def test_actuator_limits_under_noise_against_a_dense_evaluation(k1: float) -> None:
    """Each limit proved is never exceeded by the law at a measured state; each limit the
    dense evaluation exceeds is not proved. The limits sit just above and below the
    largest |u_F|, |w_F| over K + noise (k1 (L_s + E_R - r_d) + u_LM, k2 (alpha + E_PHI))."""
    time_model = TimeModel(sample_period=0.05, range_noise=0.05, bearing_noise=2.0 * DEG)
    scenario = dataclasses.replace(MEASURED, gains=Gains(k1, 2.0), time=time_model)
    u_F, w_F = _dense_commands(scenario, 200_000, seed=3)
    u_max, w_max = float(np.abs(u_F).max()), float(np.abs(w_F).max())
    for scale in (0.99, 1.01):
        u_FM, w_FM = scale * u_max, scale * w_max
        for f in prove_sampled_actuator_limits(scenario, u_FM, w_FM):
            dense = (u_F if "u_F" in f.name else w_F) * (1.0 if f.name[0] == "+" else -1.0)
            limit = u_FM if "u_F" in f.name else w_FM
            exceeded = bool(dense.max() > limit)
            if exceeded:
                assert f.verdict is not Verdict.CERTIFIED, f.name
                assert f.verdict is not Verdict.REFUTED  # never a refutation from the box
            if f.verdict is Verdict.CERTIFIED:
                assert dense.max() <= limit and f.margin < 0.0
        if scale > 1.0:  # just above the true maxima: the box is tight enough to prove them
            results = prove_sampled_actuator_limits(scenario, u_FM, w_FM)
            assert all(f.verdict is Verdict.CERTIFIED for f in results), [f.note for f in results]
