"""``viscert tune`` with a time model: gains certified by the sampled-data argument."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from sampled_loop import Loop, boundary_starts, simulate
from test_sampled_data import INSET, LEAVE_TOL, MEASURED, loop_of, run_cli
from viscert.gains.sampled_tuning import tune_sampled
from viscert.invariance.certificate import Verdict
from viscert.invariance.certify import certify
from viscert.models.parameters import DEG, Gains, TimeModel


def test_tuned_gains_are_certified_for_the_time_model_and_survive_the_simulation() -> None:
    time_model = TimeModel(sample_period=0.05, bearing_noise=0.5 * DEG)
    scenario = dataclasses.replace(MEASURED, time=time_model)
    result = tune_sampled(scenario, k1_max=20.0, k2_max=20.0, u_FM=3.0)
    assert result.certificate.verdict is Verdict.CERTIFIED
    assert result.certificate.to_json()["time_model"]["sample_period_s"] == 0.05
    assert result.ultimate is None  # the ultimate set is not certified for a sampled loop
    # With noise the actuator limits are not proved (measured states lie outside K).
    assert result.actuators and all(f.verdict is Verdict.UNKNOWN for f in result.actuators)
    chosen = dataclasses.replace(scenario, gains=Gains(result.k1, result.k2))
    assert certify(chosen, method="interval").verdict is Verdict.CERTIFIED
    loop: Loop = loop_of(chosen)
    worst = simulate(loop, boundary_starts(loop, 40, INSET, seed=5), horizon=1.0, substeps=5)
    assert np.max(worst) <= LEAVE_TOL


def test_tune_plot_with_a_time_model_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(
        capsys, "tune", "--law", "los-measured", "--sample-period", "0.05", "--plot", "x"
    )
    assert code == 2 and out == "" and "--plot: got 'x'" in err
