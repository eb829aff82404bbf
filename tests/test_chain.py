"""Convoys (issue 14): the chain certificate against its oracles.

- n = 2 is today's two-robot problem: the link's certificate is byte-identical (digest) to
  ``certify(..., method="interval")``, and the CLI's verdicts and exit codes agree;
- the handed-down bounds hold at dense random points of K under every leader vertex
  (the model's inputs evaluated in Cartesian coordinates, not the proof's polar split);
- a certified 3-robot chain, simulated as N unicycles with their own integrator in the world
  frame under random and bang-bang leader inputs, never loses a link's view, and each
  follower's commands stay inside the bounds its link handed down.
The law is passed explicitly everywhere (the default law is being changed elsewhere).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import viscert.cli.main as cli
from numpy.typing import NDArray
from viscert.convoy import Chain, certify_chain, chain_json
from viscert.invariance.certificate import Verdict
from viscert.invariance.certify import certify
from viscert.models.errors import ParameterError
from viscert.models.numeric import (
    constraint_values,
    follower_inputs,
    leader_frame,
    scenario_vector,
)
from viscert.models.parameters import FollowerLaw, Gains, LawKind, Scenario, default_scenario

FloatArray = NDArray[np.float64]
LAW = FollowerLaw(LawKind.LOS)
#: A 3-robot chain certified with these per-link gains (found by ``viscert chain --tune``;
#: they are inputs here, the verdicts are computed).
CHAIN_GAINS = (Gains(3.442, 4.036), Gains(19.97, 20.0))
#: Simulation: step [s] (explicit Euler on the sampled law: the law switches sign terms),
#: horizon [s], runs per input family, and how often the leader's input changes [s].
DT = 1e-3
HORIZON = 5.0
RUNS = 12
SWITCH_EVERY = 0.25
#: h <= 0 up to the Euler step: speeds here stay below ~60 m/s, a step moves <= 1.2e-2 m
#: and the constraints are 1-Lipschitz in position (h1 in bearing, scaled by r >= 2 r_0).
SIM_TOL = 5e-2
#: Dense check of the bounds: random points of K, and a float slack for the evaluation.
DENSE_POINTS = 200_000
EVAL_ATOL = 1e-9
#: Start states of the simulation: this relative distance inside a face of K.
NEAR = 0.02


def scenario(**changes: object) -> Scenario:
    return dataclasses.replace(default_scenario(), law=LAW, **changes)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def chain3() -> Chain:
    return certify_chain(scenario(), 3, gains=CHAIN_GAINS)


# ------------------------------------------------------------------ n = 2 is today's problem
@pytest.mark.parametrize("k2", [1.0, 0.3])  # certified, refuted (k2 < w_LM / alpha)
def test_two_robot_chain_reproduces_certify(k2: float) -> None:
    sc = scenario(gains=Gains(2.0, k2))
    chain = certify_chain(sc, 2)
    today = certify(sc, method="interval")
    (link,) = chain.links
    assert link.certificate is not None
    assert link.certificate.digest() == today.digest()
    assert chain.verdict is today.verdict
    assert chain.max_certified_length == (2 if today.verdict is Verdict.CERTIFIED else 1)


def test_cli_two_robots_matches_certify(capsys: pytest.CaptureFixture[str]) -> None:
    for k2, code in (("1", 0), ("0.3", 1)):
        flags = ["--law", "los", "--k2", k2, "--json"]
        assert cli.main(["certify", "--method", "interval", *flags]) == code
        today = json.loads(capsys.readouterr().out)
        assert cli.main(["chain", "--n", "2", *flags]) == code
        data = json.loads(capsys.readouterr().out)
        (link,) = data["links"]
        assert data["verdict"] == today["verdict"] == link["verdict"]
        assert link["margin"] == today["margin"]
        assert link["certificate_digest"] == today["digest"]
        assert link["leader_bounds"] == {"u_LM": 0.5, "w_LM": 0.3, "forward_only": False}


# ------------------------------------------------------------------ the bounds handed down
def _random_K(
    sc: Scenario, n: int, rng: np.random.Generator, *, near_boundary: bool = False
) -> tuple[FloatArray, ...]:
    """(x, y, beta) uniform in bearing, range and heading over K (r in [2 r_0, front(phi)]);
    ``near_boundary``: within NEAR of a face (bearing, front or collision), inside."""
    a, D, r0 = sc.sensor.alpha, sc.sensor.front_distance, sc.formation.r_0
    phi = rng.uniform(-a, a, n)
    r = rng.uniform(2 * r0, D / np.cos(phi))
    if near_boundary:
        face = rng.integers(0, 3, n)
        side = np.where(rng.random(n) < 0.5, -1.0, 1.0)
        phi = np.where(face == 0, side * a * (1 - NEAR), phi)
        r = np.where(face == 1, D / np.cos(phi) * (1 - NEAR), r)
        r = np.where(face == 2, 2 * r0 * (1 + NEAR), r)
    beta = rng.uniform(-math.pi, math.pi, n)
    bearing = beta + phi  # direction from F to L in L's frame
    return -r * np.cos(bearing), -r * np.sin(bearing), beta


def test_handed_down_bounds_hold_densely(chain3: Chain) -> None:
    rng = np.random.default_rng(14)
    for link in chain3.links:
        down, cert = link.handed_down, link.certificate
        assert down is not None and down.proved and cert is not None
        sc = cert.scenario
        x, y, beta = _random_K(sc, DENSE_POINTS, rng)
        lo_u, hi_u = sc.leader.u_L_interval
        law = follower_inputs(sc.law.kind)
        u_seen, w_seen = [], []
        for u_L in (lo_u, hi_u):
            for w_L in (-sc.leader.w_LM, sc.leader.w_LM):
                u_F, w_F = law(x, y, beta, u_L, w_L, *scenario_vector(sc))
                u_seen.append(u_F)
                w_seen.append(w_F)
        u, w = np.concatenate(u_seen), np.concatenate(w_seen)
        ok = np.isfinite(u) & np.isfinite(w)
        assert down.u_max is not None and down.u_min is not None and down.w_max is not None
        assert u[ok].max() <= down.u_max + EVAL_ATOL
        assert u[ok].min() >= down.u_min - EVAL_ATOL
        assert np.abs(w[ok]).max() <= down.w_max + EVAL_ATOL
        # and they are bounds of these inputs, not arbitrary large numbers
        assert u[ok].max() >= 0.9 * down.u_max
        assert np.abs(w[ok]).max() >= 0.5 * down.w_max


def test_next_link_uses_the_proved_bounds(chain3: Chain) -> None:
    first, second = chain3.links
    assert first.handed_down is not None
    assert second.leader == first.handed_down.leader_bounds()
    assert chain3.verdict is Verdict.CERTIFIED and chain3.max_certified_length == 3
    growth = chain_json(chain3)["bound_growth"]
    assert growth[1]["u_ratio"] == pytest.approx(second.leader.u_LM / first.leader.u_LM)
    assert growth[1]["u_ratio"] > 1.0 and growth[1]["w_ratio"] > 1.0  # they grow


# ------------------------------------------------------------------ simulation of the chain
def _leader_inputs(
    kind: str, sc: Scenario, steps: int, rng: np.random.Generator
) -> tuple[FloatArray, FloatArray]:
    """(u_L, w_L) per step and run: piecewise constant, uniform in the box or at its vertices."""
    per = max(1, round(SWITCH_EVERY / DT))
    pieces = steps // per + 1
    lo_u, hi_u = sc.leader.u_L_interval
    w = sc.leader.w_LM
    if kind == "random":
        u = rng.uniform(lo_u, hi_u, (pieces, RUNS))
        om = rng.uniform(-w, w, (pieces, RUNS))
    else:
        u = np.where(rng.random((pieces, RUNS)) < 0.5, lo_u, hi_u)
        om = np.where(rng.random((pieces, RUNS)) < 0.5, -w, w)
    return np.repeat(u, per, axis=0)[:steps], np.repeat(om, per, axis=0)[:steps]


def simulate_chain(
    scs: list[Scenario], kind: str, seed: int
) -> tuple[float, list[tuple[FloatArray, FloatArray]]]:
    """World-frame unicycles, each follower's law fed by its predecessor's actual inputs.

    Returns the largest h_k of any link at any step and, per follower, its (u_F, w_F) at
    every step (stacked over runs).
    """
    rng = np.random.default_rng(seed)
    steps = round(HORIZON / DT)
    u_L, w_L = _leader_inputs(kind, scs[0], steps, rng)
    # every link starts at a random state of K near its boundary (any heading error)
    poses = [np.zeros((3, RUNS))]
    for sc in scs:
        x, y, b = _random_K(sc, RUNS, rng, near_boundary=True)
        xL, yL, tL = poses[-1]
        c, s = np.cos(tL), np.sin(tL)
        poses.append(np.stack([xL + c * x - s * y, yL + s * x + c * y, tL + b]))
    frame, h = leader_frame(), constraint_values()
    laws = [follower_inputs(sc.law.kind) for sc in scs]
    worst_h = -np.inf
    seen: list[list[tuple[FloatArray, FloatArray]]] = [[] for _ in scs]
    for k in range(steps):
        inputs = [(u_L[k], w_L[k])]
        for i, sc in enumerate(scs):
            x, y, b = frame(*poses[i], *poses[i + 1])
            b = np.angle(np.exp(1j * b))
            vec = scenario_vector(sc)
            worst_h = max(worst_h, float(np.max(np.stack(h(x, y, b, *vec)))))
            u_F, w_F = laws[i](x, y, b, *inputs[i], *vec)
            inputs.append((u_F, w_F))
            seen[i].append((u_F, w_F))
        for i in range(len(poses)):  # explicit Euler of every unicycle with this step's inputs
            u, w = inputs[i]
            x, y, t = poses[i]
            poses[i] = np.stack([x + DT * u * np.cos(t), y + DT * u * np.sin(t), t + DT * w])
    out = [(np.stack([u for u, _ in f]), np.stack([w for _, w in f])) for f in seen]
    return worst_h, out


@pytest.mark.parametrize("kind", ["random", "bang-bang"])
def test_certified_chain_never_loses_a_link(chain3: Chain, kind: str) -> None:
    scs = [link.certificate.scenario for link in chain3.links if link.certificate is not None]
    assert chain3.verdict is Verdict.CERTIFIED and len(scs) == 2
    worst_h, inputs = simulate_chain(scs, kind, seed=0 if kind == "random" else 1)
    assert worst_h <= SIM_TOL
    for link, (u_F, w_F) in zip(chain3.links, inputs, strict=True):
        down = link.handed_down
        assert down is not None and down.u_max is not None and down.u_min is not None
        assert down.w_max is not None
        assert u_F.max() <= down.u_max + EVAL_ATOL and u_F.min() >= down.u_min - EVAL_ATOL
        assert np.abs(w_F).max() <= down.w_max + EVAL_ATOL


def test_the_simulation_sees_a_lost_link(chain3: Chain) -> None:
    """The oracle can fail: link 2 with today's default gains (refuted for the box link 1
    hands down) loses its view in the same simulation."""
    first, second = (link.certificate for link in chain3.links)
    assert first is not None and second is not None
    weak = dataclasses.replace(second.scenario, gains=Gains(2.0, 1.0))
    assert certify_chain(weak, 2).verdict is Verdict.REFUTED
    worst_h, _ = simulate_chain([first.scenario, weak], "bang-bang", seed=1)
    assert worst_h > SIM_TOL


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["--n", "1"], "--n"),
        (["--n", "65"], "--n"),
        (["--n", "2.5"], "--n"),
        (["--n", "3", "--tune", "--k1", "2"], "--k1"),
        (["--n", "3", "--k1-max", "5"], "--k1-max"),
        (["--n", "3", "--rd", "-1"], "rd"),
        (["--n", "3", "--max-boxes", "0"], "max_boxes"),
        (["--law", "los"], "--n"),
    ],
)
def test_cli_bad_input_names_the_field(
    argv: list[str], field: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["chain", "--law", "los", *argv]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith(f"viscert: error: {field}:") and err.count("\n") == 1


def test_api_bad_robots_and_gains() -> None:
    with pytest.raises(ParameterError, match=r"^n: got"):
        certify_chain(scenario(), 1)
    with pytest.raises(ParameterError, match=r"^gains: got"):
        certify_chain(scenario(), 3, gains=CHAIN_GAINS[:1])
