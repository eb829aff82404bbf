"""SOS for the law a camera-only follower runs (los-measured): its polynomial form on every face
against the generated numeric model, the split of the side faces at rho = r_d, exact
certificates and files, and soundness against the dense falsifier."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from fractions import Fraction

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from test_sampling import los_scenarios, vertex_max
from viscert.invariance.certificate import Verdict
from viscert.invariance.sampling import falsify
from viscert.invariance.sos import certify_sos, sos_search
from viscert.invariance.sos.certificate_file import dumps, verify_text
from viscert.invariance.sos.exact import ARITHMETIC
from viscert.invariance.sos.polynomial import FacePolynomials, Poly, face_polynomials
from viscert.models.errors import ParameterError
from viscert.models.numeric import FaceModel, face_models, scenario_vector
from viscert.models.parameters import FollowerLaw, Gains, LawKind, Scenario, default_scenario

MEASURED = LawKind.LOS_MEASURED
#: The generated numpy parts and the exact polynomials evaluated in float64: only rounding.
PART_ATOL = 1e-9
#: Dense points per face in the model comparison.
POINTS = 400
#: Sampling grid of the soundness check (points per free coordinate).
GRID = 41
#: A perturbation no rounding can absorb.
TINY = Fraction(1, 2**60)


def measured(scenario: Scenario | None = None, **changes: object) -> Scenario:
    base = default_scenario() if scenario is None else scenario
    return dataclasses.replace(base, law=FollowerLaw(MEASURED), **changes)  # type: ignore[arg-type]


def evaluate(poly: Poly, slots: tuple[np.ndarray, ...]) -> np.ndarray:
    out = np.zeros_like(slots[0])
    for mono, v in poly.items():
        term = np.full_like(slots[0], float(v))
        for x, e in zip(slots, mono, strict=True):
            term = term * x**e
        out = out + term
    return out


def pieces_of(fps: tuple[FacePolynomials, ...], face: str) -> list[FacePolynomials]:
    return [fp for fp in fps if fp.face == face or fp.face.startswith(face + "[")]


def face_points(
    model: FaceModel, scenario: Scenario, rng: np.random.Generator, n: int
) -> dict[str, np.ndarray]:
    """Random points of the face (free coordinates by name), rho kept > 0."""
    coords = [rng.uniform(lo, hi, n) for lo, hi in model.bounds(scenario)]
    named = dict(zip((str(v) for v in model.free), coords, strict=True))
    if "rho" in named:
        named["rho"] = np.maximum(named["rho"], 1e-3 * scenario.sensor.L_s)
    return named


def slots_at(
    fp: FacePolynomials, model: FaceModel, named: dict[str, np.ndarray], scenario: Scenario
) -> tuple[np.ndarray, ...]:
    """The four slot values of the points: (cos phi or rho / L_s, sin phi, cos th, sin th)."""
    n = len(next(iter(named.values())))
    if "phi" in named:
        phi = named["phi"]
    else:  # phi = +-alpha on the side faces and at the corners
        sign = -1.0 if model.face.name.startswith(("side-", "corner-")) else 1.0
        phi = np.full(n, sign * scenario.sensor.alpha)
    theta = named.get("theta", np.zeros(n))
    x0 = named["rho"] / scenario.sensor.L_s if fp.range_interval is not None else np.cos(phi)
    return x0, np.sin(phi), np.cos(theta), np.sin(theta)


def check_face_forms(scenario: Scenario, seed: int) -> None:
    """Every piece's polynomial equals (or encloses) c^m t^n times the model's parts."""
    rng = np.random.default_rng(seed)
    fps = face_polynomials(scenario, degree=4)
    for model in face_models(MEASURED, scenario.include_collision):
        pieces = pieces_of(fps, model.face.name)
        assert pieces, model.face.name
        named = face_points(model, scenario, rng, POINTS)
        coords = [named[str(v)] for v in model.free]
        parts = model.parts(*coords, *scenario_vector(scenario))
        for fp in pieces:
            slots = slots_at(fp, model, named, scenario)
            inside = np.ones(POINTS, dtype=bool)
            if fp.range_interval is not None:
                lo, hi = (float(v) for v in fp.range_interval)
                inside = (slots[0] >= lo) & (slots[0] <= hi)
                assert inside.any(), fp.face
            # The cleared denominator: c^m where phi varies, t^n where rho does.
            power = fp.power if fp.range_interval is None else fp.range_power
            weight = slots[0] ** power
            for name, value in zip(("c0", "c1", "c2", "b_u", "b_w"), parts, strict=True):
                true = np.broadcast_to(np.asarray(value, dtype=float), inside.shape) * weight
                pp = fp.parts[name]
                err = float(pp.error) + PART_ATOL * (1.0 + np.abs(true))
                low = evaluate(pp.lower, slots) - err
                high = evaluate(pp.upper, slots) + err
                assert np.all((low <= true)[inside]), (fp.face, name)
                assert np.all((true <= high)[inside]), (fp.face, name)
                if pp.lower == pp.upper:
                    np.testing.assert_allclose(
                        evaluate(pp.upper, slots)[inside], true[inside], rtol=0, atol=1e-7
                    )


def test_polynomials_equal_the_model_on_every_face() -> None:
    """Dense evaluation: the default scenario, with and without the collision face."""
    check_face_forms(measured(), seed=11)
    check_face_forms(measured(include_collision=False), seed=12)


@settings(max_examples=6)
@given(scenario=los_scenarios(MEASURED))
def test_polynomials_equal_the_model_for_random_scenarios(scenario: Scenario) -> None:
    check_face_forms(scenario, seed=13)


def test_side_faces_are_split_at_rho_equal_r_d_with_overlapping_pieces() -> None:
    sc = measured()
    fps = face_polynomials(sc, degree=4)
    root = Fraction(sc.formation.r_d) / Fraction(sc.sensor.L_s)
    t_lo = Fraction(2 * Fraction(sc.formation.r_0)) / Fraction(sc.sensor.L_s)
    for side in ("side+", "side-"):
        low, high = pieces_of(fps, side)
        assert low.face == f"{side}[rho<=r_d]" and high.face == f"{side}[rho>=r_d]"
        assert low.range_interval is not None and high.range_interval is not None
        # The pieces cover [t_lo, 1] and both contain the root (rounded outward).
        assert low.range_interval[0] <= t_lo and high.range_interval[1] == 1
        assert high.range_interval[0] <= root <= low.range_interval[1]
        # sgn(r_d - rho) = +1 below r_d: c0 = -u_LM sin(alpha) / (L_s t) times t, and -1 above.
        c0_low = float(low.parts["c0"].upper[(0, 0, 0, 0)])
        c0_high = float(high.parts["c0"].upper[(0, 0, 0, 0)])
        want = sc.leader.u_LM * math.sin(sc.sensor.alpha) / sc.sensor.L_s
        np.testing.assert_allclose((c0_low, c0_high), (-want, want), rtol=1e-15)
    # The law's sgn(0) = 0 at rho = r_d: the true hdot there is the mean of the two pieces'
    # polynomials, so the larger one bounds it (the covering argument of the split).
    model = next(m for m in face_models(MEASURED, True) if m.face.name == "side+")
    theta = np.linspace(-math.pi, math.pi, 721)
    rho = np.full_like(theta, sc.formation.r_d)
    parts = model.parts(rho, theta, *scenario_vector(sc))
    true = vertex_max(tuple(np.broadcast_to(p, theta.shape) for p in parts), sc)
    low, high = pieces_of(fps, "side+")
    slots = (np.full_like(theta, float(root)), np.zeros_like(theta), np.cos(theta), np.sin(theta))
    bound = np.full_like(theta, -np.inf)
    for fp in (low, high):
        for u, w in itertools.product(sc.leader.u_L_interval, (-sc.leader.w_LM, sc.leader.w_LM)):
            weights = (("c0", 1.0), ("c1", sc.gains.k1), ("c2", sc.gains.k2))
            weights += (("b_u", u), ("b_w", w))
            poly = sum(
                (g * evaluate(fp.parts[n].upper, slots) for n, g in weights),
                np.zeros_like(theta),
            )
            bound = np.maximum(bound, poly / float(root) ** fp.range_power)
    assert np.all(true <= bound + PART_ATOL)
    assert np.any(true < bound - 1e-3)  # the true value at the root is not a piece's own


def test_default_gains_are_certified_exactly() -> None:
    sc = measured()
    cert = certify_sos(sc)
    assert cert.verdict is Verdict.CERTIFIED and cert.arithmetic == ARITHMETIC
    assert {f.name for f in cert.faces} >= {"side+[rho<=r_d]", "side+[rho>=r_d]", "front"}
    # An upper bound of max hdot: never below what dense sampling finds.
    assert max(smp.margin for smp in falsify(sc, grid=GRID)) <= cert.margin


def test_refuted_gains_are_not_certified() -> None:
    """(2, 1): refuted at the far end of the side faces (k1 pushes out, k2 alpha holds)."""
    sc = measured(gains=Gains(2.0, 1.0))
    assert max(smp.margin for smp in falsify(sc, grid=GRID)) > 0.0
    assert certify_sos(sc).verdict is Verdict.UNKNOWN


@settings(max_examples=8)
@given(k1=st.floats(0.2, 4.0), k2=st.floats(0.4, 4.0))
def test_sos_never_certifies_what_sampling_refutes(k1: float, k2: float) -> None:
    sc = measured(gains=Gains(k1, k2))
    cert = certify_sos(sc)
    assert cert.verdict is not Verdict.REFUTED
    if cert.verdict is Verdict.CERTIFIED:
        assert max(smp.margin for smp in falsify(sc, grid=GRID)) <= cert.margin < 0.0


def test_without_the_collision_face_the_side_faces_reach_rho_zero() -> None:
    """t = rho / L_s in [0, 1]: t hdot <= -delta there proves hdot <= -delta for rho > 0."""
    sc = measured(include_collision=False)
    low = pieces_of(face_polynomials(sc, degree=4), "side+")[0]
    assert low.range_interval is not None and low.range_interval[0] == 0
    cert = certify_sos(sc)
    assert cert.verdict is Verdict.CERTIFIED
    assert max(smp.margin for smp in falsify(sc, grid=GRID)) <= cert.margin


def rejected(text: str) -> bool:
    """The file fails the check, or is refused as not matching the model (exit 1 or 2)."""
    try:
        return not verify_text(text)[0]
    except ParameterError:
        return True


def test_certificate_file_round_trip_and_tampering() -> None:
    sc = measured()
    run = sos_search(sc, degree=4, mode="margin")
    assert run.verified
    text = dumps(sc, run.degree, run.certificates)
    ok, messages = verify_text(text)
    assert ok, messages
    data = json.loads(text)
    # A multiplier of a side piece moved by 2^-60: the exact identity fails.
    index = next(i for i, c in enumerate(data["conditions"]) if c["face"] == "side+[rho>=r_d]")
    entry = data["conditions"][index]
    entry["gram"][0][0] = str(Fraction(entry["gram"][0][0]) + TINY)
    assert not verify_text(json.dumps(data))[0]
    # The same multipliers claimed for the paper's law: not that law's conditions.
    data = json.loads(text)
    data["scenario"]["law"] = "los"
    assert rejected(json.dumps(data))
    # One piece of a split face dropped: a model condition has no certificate.
    data = json.loads(text)
    data["conditions"] = [c for c in data["conditions"] if c["face"] != "side-[rho<=r_d]"]
    ok, messages = verify_text(json.dumps(data))
    assert not ok and any("no certificate" in m for m in messages)


def test_cli_certify_sos_measured_then_check_sos(tmp_path, capsys) -> None:
    from viscert.cli.main import main

    path = tmp_path / "measured.sos.json"
    argv = ["certify", "--law", "los-measured", "--method", "sos", "--sos-file", str(path)]
    assert main([*argv, "--json"]) == 0
    cert = json.loads(capsys.readouterr().out)
    assert cert["verdict"] == "certified" and cert["inputs"]["law"] == "los-measured"
    assert main(["check-sos", str(path)]) == 0
    capsys.readouterr()
    data = json.loads(path.read_text())
    entry = next(c for c in data["conditions"] if c["face"] == "side-[rho<=r_d]")
    entry["multipliers"][0]["gram"][1][1] = str(Fraction(entry["multipliers"][0]["gram"][1][1]) * 3)
    path.write_text(json.dumps(data))
    assert main(["check-sos", str(path)]) == 1


def test_least_k1_for_measured_is_a_sound_certificate() -> None:
    """The least k1 at k2 = 2 from one SDP (what ``region --method sos --k2 2`` reports):
    SOS certifies it again in margin mode, dense sampling stays below that margin, the
    interval method does not refute it, and 5 % less k1 has no SOS certificate."""
    from viscert.invariance.certify import certify
    from viscert.invariance.sos import least_k1_sos

    k1 = least_k1_sos(measured(), 2.0)
    assert k1 is not None and k1 > 0.0
    sc = measured(gains=Gains(k1, 2.0))
    cert = certify_sos(sc)
    assert cert.verdict is Verdict.CERTIFIED
    assert max(smp.margin for smp in falsify(sc, grid=GRID)) <= cert.margin
    assert certify(sc, method="interval").verdict is not Verdict.REFUTED
    assert certify_sos(measured(gains=Gains(0.95 * k1, 2.0))).verdict is Verdict.UNKNOWN


def test_touching_collision_face_is_unknown_not_an_error() -> None:
    """r_d = 2 r_0: the root of sgn(r_d - rho) is the side faces' lower end (a one-point
    piece), and hdot3 = u_L cos(theta) reaches u_LM > 0 on the collision face."""
    sc = measured()
    formation = dataclasses.replace(sc.formation, r_d=2 * sc.formation.r_0)
    touching = measured(formation=formation)
    low = pieces_of(face_polynomials(touching, degree=4), "side+")[0]
    assert low.range_interval is not None
    assert low.range_interval[0] <= Fraction(formation.r_d) / Fraction(sc.sensor.L_s)
    assert max(smp.margin for smp in falsify(touching, grid=GRID)) > 0.0
    assert certify_sos(touching).verdict is Verdict.UNKNOWN
