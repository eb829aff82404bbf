"""Sampled control, latency and noise (issue 11): fields, the certificate, its evidence.

The oracle is :mod:`sampled_loop`, an independent simulation of the sampled follower (its
own kinematics, law, RK4, held commands, greedy worst leader and worst-sign noise).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytest
import sympy as sp
from sampled_loop import Loop, boundary_starts, simulate
from viscert.cli.main import main
from viscert.invariance.certificate import Verdict
from viscert.invariance.certify import certify
from viscert.invariance.sampled_search import largest_certified
from viscert.models import symbols as s
from viscert.models.closed_loop import polar_closed_loop
from viscert.models.lie import face_split
from viscert.models.parameters import (
    DEG,
    FollowerLaw,
    Gains,
    LawKind,
    Scenario,
    TimeModel,
    default_scenario,
)
from viscert.models.sampled import command_split
from viscert.models.visibility import boundary_faces

#: Starts are this far inside dK [m or rad]; a state counts as lost beyond LEAVE_TOL.
INSET = 1e-4
LEAVE_TOL = 1e-6
#: los-measured, gains certified in continuous time for the default formation.
MEASURED = dataclasses.replace(
    default_scenario(), gains=Gains(1.0, 2.0), law=FollowerLaw(LawKind.LOS_MEASURED)
)


def with_time(scenario: Scenario, **time: float) -> Scenario:
    return dataclasses.replace(scenario, time=TimeModel(**time))


def loop_of(scenario: Scenario) -> Loop:
    f, t = scenario.formation, scenario.time
    return Loop(
        alpha=scenario.sensor.alpha,
        L_s=scenario.sensor.L_s,
        r_0=f.r_0,
        r_d=f.r_d,
        u_LM=scenario.leader.u_LM,
        w_LM=scenario.leader.w_LM,
        k1=scenario.gains.k1,
        k2=scenario.gains.k2,
        T_S=t.sample_period,
        tau=t.latency,
        e_r=t.range_noise,
        e_phi=t.bearing_noise,
    )


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exit_:
        code = int(exit_.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------------------------ the symbolic forms
@pytest.mark.parametrize("face", boundary_faces(True), ids=lambda f: f.name)
def test_command_split_with_the_law_is_the_continuous_time_hdot(face: object) -> None:
    """Substituting the CT law into the command split gives the CT hdot (numerically)."""
    kind = LawKind.LOS_MEASURED
    split = command_split(face)  # type: ignore[arg-type]
    loop = polar_closed_loop(kind)
    fixed = dict(face.fixed)  # type: ignore[attr-defined]
    sampled = split.recombine().subs({s.u_F: loop.u_F, s.w_F: loop.w_F})
    sampled = sampled.subs(s.rho, fixed.get(s.rho, s.rho)).subs(s.phi, fixed.get(s.phi, s.phi))
    ct = face_split(kind, face).recombine()  # type: ignore[arg-type]
    rng = np.random.default_rng(3)
    values = default_scenario().symbol_values()
    for _ in range(20):
        point = {sym: float(values[str(sym)]) for sym in s.SCENARIO}
        point.update({s.u_L: rng.uniform(-0.5, 0.5), s.w_L: rng.uniform(-0.3, 0.3)})
        for v, lo, hi in face.free:  # type: ignore[attr-defined]
            a = float(sp.sympify(lo).subs(point))
            b = float(sp.sympify(hi).subs(point))
            point[v] = rng.uniform(a, b)
        at = cast(Any, point)  # sympy's stubs do not take a dict of floats
        got, want = cast(Any, sampled.subs(at)), cast(Any, ct.subs(at))
        assert float(got) == pytest.approx(float(want), abs=1e-9)


# ------------------------------------------------------------------ fields and zero
def test_all_zero_is_the_continuous_time_certificate() -> None:
    for scenario in (default_scenario(), MEASURED):
        explicit = with_time(scenario, sample_period=0.0, latency=0.0)
        assert (
            certify(explicit, method="interval").digest()
            == certify(scenario, method="interval").digest()
        )


def test_zero_flags_give_identical_json(capsys: pytest.CaptureFixture[str]) -> None:
    # the paper's law at these gains is refuted (front corners)
    base = ["certify", "--law", "los", "--k1", "1", "--k2", "2", "--json"]
    code, out, _ = run_cli(capsys, *base)
    zero = ["--sample-period", "0", "--latency", "0", "--range-noise", "0"]
    code0, out0, _ = run_cli(capsys, *base, *zero, "--bearing-noise-deg", "0")
    assert code == code0 == 1
    assert json.loads(out)["digest"] == json.loads(out0)["digest"]
    assert json.loads(out0)["time_model"] == {
        "sample_period_s": 0.0,
        "latency_s": 0.0,
        "range_noise_m": 0.0,
        "bearing_noise_deg": 0.0,
    }


@pytest.mark.parametrize(
    ("flag", "key"),
    [
        ("--sample-period", "sample_period"),
        ("--latency", "latency"),
        ("--range-noise", "range_noise"),
        ("--bearing-noise-deg", "bearing_noise_deg"),
    ],
)
@pytest.mark.parametrize("value", ["-0.01", "nan", "inf", "-inf"])
def test_bad_values_exit_2_naming_the_field(
    capsys: pytest.CaptureFixture[str], flag: str, key: str, value: str
) -> None:
    code, out, err = run_cli(capsys, "certify", f"{flag}={value}")
    assert code == 2 and out == ""
    assert err.startswith(f"viscert: error: {key}: got ") and "Traceback" not in err


def test_bad_config_and_map_values_name_the_key(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    config = tmp_path / "c.toml"
    config.write_text("latency = -1.0\n")
    code, _, err = run_cli(capsys, "certify", "--config", str(config))
    assert code == 2 and "latency: got -1.0" in err
    from viscert.models.map_format import default_map_text

    text = default_map_text().replace("\n[follower]\n", "\n[follower]\nrange_noise_m = -0.5\n", 1)
    path = tmp_path / "m.toml"
    path.write_text(text)
    code, _, err = run_cli(capsys, "tune", "--map", str(path))
    assert code == 2 and "follower.range_noise_m: got -0.5" in err


def test_map_keys_are_read_and_the_mission_tools_certify_for_them(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    import tomllib

    from viscert.models.map_format import default_map_text, parse_map

    text = default_map_text().replace("\n[follower]\n", "\n[follower]\nsample_period_s = 0.02\n", 1)
    assert parse_map(tomllib.loads(text)).scenario.time.sample_period == 0.02
    path = tmp_path / "m.toml"
    path.write_text(text)
    argv = ("check-mission", "--map", str(path), "--k1", "0.95", "--k2", "1.9", "--R-L", "3.2")
    out_dir = str(tmp_path / "out")
    code, out, err = run_cli(capsys, *argv, "--follower-offset", "0.5", "--out", out_dir, "--json")
    assert code == 3, err  # every cell certified for T_S = 0.02 s; the tubes are unknown
    plan = json.loads(out)
    assert plan["time_model"]["sample_period_s"] == 0.02
    assert all(c["verdict"] == "certified" for c in plan["cells"])
    assert plan["proofs"]["tubes"]["status"] == "unknown"


@pytest.mark.parametrize("command", ["reach"])
def test_continuous_time_commands_refuse_a_time_model(
    capsys: pytest.CaptureFixture[str], command: str
) -> None:
    code, out, err = run_cli(capsys, command, "--latency", "0.05")
    assert code == 2 and out == "" and "latency: got 0.05" in err


def test_sos_refuses_a_time_model(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "certify", "--method", "sos", "--bearing-noise-deg", "1")
    assert code == 2 and "bearing_noise_deg: got 1.0" in err


# ------------------------------------------------------------------ verdicts
def test_certificate_json_names_the_time_model(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["certify", "--law", "los-measured", "--k1", "1", "--k2", "2"]
    code, out, _ = run_cli(
        capsys,
        *argv,
        "--sample-period",
        "0.02",
        "--latency",
        "0.005",
        "--range-noise",
        "0.01",
        "--bearing-noise-deg",
        "0.5",
        "--json",
    )
    cert = json.loads(out)
    assert code == 0 and cert["verdict"] == "certified"
    assert cert["time_model"] == {
        "sample_period_s": 0.02,
        "latency_s": 0.005,
        "range_noise_m": 0.01,
        "bearing_noise_deg": 0.5,
    }
    assert "sampled-data argument" in cert["arithmetic"]
    data = cert["sampled_data"]
    assert data["measured_spread_phi_rad"] > 0.5 * DEG + data["reach_back_phi_rad"]


def test_hopeless_bearing_noise_is_refuted_with_the_reason() -> None:
    cert = certify(with_time(MEASURED, bearing_noise=40 * DEG), method="interval")
    assert cert.verdict is Verdict.REFUTED
    assert "outside the field of view" in cert.reason
    cex = cert.counterexample
    assert cex is not None and cex.hdot_lower is not None and cex.hdot_lower > 0.0
    # The oracle: the simulated loop with that noise leaves K from next to the point.
    loop = loop_of(with_time(MEASURED, sample_period=0.05, bearing_noise=40 * DEG))
    worst = simulate(loop, boundary_starts(loop, 30, INSET, seed=1), horizon=1.0)
    assert np.max(worst) > LEAVE_TOL


def test_hopeless_with_latency_is_unknown_never_refuted() -> None:
    cert = certify(with_time(MEASURED, latency=0.05, bearing_noise=40 * DEG), method="interval")
    assert cert.verdict is Verdict.UNKNOWN and "outside the field of view" in cert.reason


def test_fixed_law_is_unknown_with_the_reason() -> None:
    scenario = dataclasses.replace(MEASURED, law=FollowerLaw(LawKind.FIXED, 0.2))
    cert = certify(with_time(scenario, sample_period=0.01), method="interval")
    assert cert.verdict is Verdict.UNKNOWN and "fixed law" in cert.reason


def test_the_continuous_time_falsifier_refutes_without_latency() -> None:
    # k2 = 1 cannot hold the side faces of los-measured even in continuous time.
    scenario = dataclasses.replace(MEASURED, gains=Gains(2.0, 1.0))
    cert = certify(with_time(scenario, sample_period=0.01), method="auto")
    assert cert.verdict is Verdict.REFUTED and "zero measurement error" in cert.reason


# ------------------------------------------------------------------ evidence
#: Random scenarios around the default formation (seeded), each with latency and noise.
EVIDENCE = [
    (1.0, 2.0, 0.0, 0.0, 0.0),
    (1.5, 2.5, 0.01, 0.005, 0.2),
    (2.0, 3.0, 0.0, 0.02, 0.5),
]


@pytest.mark.parametrize(("k1", "k2", "tau", "e_r", "e_phi_deg"), EVIDENCE)
def test_simulation_never_leaves_k_at_the_certified_max_sample_period(
    k1: float, k2: float, tau: float, e_r: float, e_phi_deg: float
) -> None:
    scenario = with_time(
        dataclasses.replace(MEASURED, gains=Gains(k1, k2)),
        latency=tau,
        range_noise=e_r,
        bearing_noise=e_phi_deg * DEG,
    )
    found = largest_certified(scenario, "sample_period", steps=4)
    assert found.value is not None and found.value > 0.0
    assert found.certificate.verdict is Verdict.CERTIFIED
    at_max = dataclasses.replace(
        scenario, time=dataclasses.replace(scenario.time, sample_period=found.value)
    )
    loop = loop_of(at_max)
    starts = boundary_starts(loop, 60, INSET, seed=int(k1 * 10 + k2))
    worst = simulate(loop, starts, horizon=max(0.5, 10 * found.value), substeps=5)
    assert np.max(worst) <= LEAVE_TOL


def test_simulation_leaves_k_well_above_the_certified_period() -> None:
    """The documented scenario: los-measured, k1 = 1, k2 = 2, default formation. Certified
    up to ~0.1 s; the simulated sampled loop loses L at T_S = 1 s (the bound is not vacuous)."""
    loop = loop_of(with_time(MEASURED, sample_period=1.0))
    worst = simulate(loop, boundary_starts(loop, 60, INSET, seed=0), horizon=6.0)
    assert np.max(worst) > 1e-2
    assert certify(with_time(MEASURED, sample_period=1.0), method="interval").verdict is not (
        Verdict.CERTIFIED
    )


def test_max_sample_period_cli(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["certify", "--law", "los-measured", "--k1", "1", "--k2", "2", "--max-sample-period"]
    code, out, _ = run_cli(capsys, *argv, "--json")
    cert = json.loads(out)
    assert code == 0 and cert["verdict"] == "certified"
    value = cert["max_sample_period"]
    assert value > 0.0 and cert["time_model"]["sample_period_s"] == value
    steps = cert["max_sample_period_search"]["steps"]
    assert all(st["verdict"] != "certified" for st in steps if st["value"] > value)
    again = certify(with_time(MEASURED, sample_period=value), method="interval")
    assert again.verdict is Verdict.CERTIFIED
    assert math.isfinite(cert["max_sample_period_search"]["smallest_not_certified"])


def test_max_bearing_noise_cli(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["certify", "--law", "los-measured", "--k1", "1", "--k2", "2"]
    code, out, _ = run_cli(
        capsys, *argv, "--sample-period", "0.02", "--max-bearing-noise", "--json"
    )
    cert = json.loads(out)
    assert code == 0 and cert["max_bearing_noise_deg"] > 0.0
    assert cert["time_model"]["bearing_noise_deg"] == pytest.approx(cert["max_bearing_noise_deg"])
    code, _, err = run_cli(capsys, *argv, "--max-bearing-noise", "--bearing-noise-deg", "1")
    assert code == 2 and "--bearing-noise-deg" in err
