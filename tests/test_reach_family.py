"""The family of shrunken copies of K: faces, subsets, volumes (viscert.reachability)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from viscert.invariance.certificate import Verdict
from viscert.models import symbols as s
from viscert.models.closed_loop import cartesian_closed_loop, polar_closed_loop
from viscert.models.errors import ParameterError
from viscert.models.numeric import (
    closed_loop_rhs,
    constraint_values,
    polar_to_cartesian,
    scenario_vector,
)
from viscert.models.parameters import (
    FollowerLaw,
    Formation,
    Gains,
    LawKind,
    LeaderBounds,
    Scenario,
    Sensor,
    default_scenario,
)
from viscert.reachability.family import Member, certify_member, full_member, member_faces
from viscert.reachability.volume import in_member, inner_boxes, k_volume

#: Central-difference step and the agreement it allows between face parts and hdot.
FD_STEP = 1e-6
FD_ATOL = 1e-5
#: Monte Carlo of K's volume: samples and the allowed number of standard errors.
VOLUME_SAMPLES = 200_000
VOLUME_SIGMAS = 5.0


def formation_k15(k1: float = 1.5) -> Scenario:
    """The issue's under-tuned formation (alpha 30 deg, L_s 5, r_d 2, r_0 0.25)."""
    sensor = Sensor(math.radians(30.0), 5.0)
    return Scenario(
        Formation(0.25, 2.0, sensor),
        LeaderBounds(1.0, 0.5),
        Gains(k1, 2.0),
        FollowerLaw(LawKind.LOS),  # the law (then the default)
    )


@pytest.mark.parametrize("kind", list(LawKind))
def test_closed_loop_does_not_see_the_set(kind: LawKind) -> None:
    """The reuse of K's faces for a smaller set needs a closed loop free of alpha, L_s, r_0."""
    set_symbols = {s.alpha, s.L_s, s.r_0}
    assert not cartesian_closed_loop(kind).rates.free_symbols & set_symbols
    assert not polar_closed_loop(kind).rates.free_symbols & set_symbols


def _h_of_face(name: str, member: Member, q: np.ndarray) -> float:
    """The member's constraint of face ``name`` at the Cartesian state q (direct formula)."""
    rho = math.hypot(q[0], q[1])
    phi = math.remainder(math.atan2(-q[1], -q[0]) - q[2], 2 * math.pi)
    table = {
        "side+": phi - member.alpha,
        "side-": -phi - member.alpha,
        "collision": member.rho_lo - rho,
        "front": rho - member.front / math.cos(phi),
        "cap+": rho - member.cap,
        "cap-": rho - member.cap,
    }
    return table[name]


@pytest.mark.parametrize("kind", [LawKind.LOS, LawKind.FIXED])
def test_member_faces_are_hdot_of_the_original_loop(kind: LawKind) -> None:
    """Each face's affine parts, evaluated as the family does, equal d/dt of the member's
    h along the ORIGINAL closed loop (central differences of the Cartesian simulation rhs)."""
    scenario = dataclasses.replace(formation_k15(), law=FollowerLaw(kind, 0.2))
    member = Member(math.radians(27.0), 4.2, 4.6, 0.7)
    rhs = closed_loop_rhs(kind)
    params = scenario_vector(scenario)
    rng = np.random.default_rng(3)
    names = set()
    checked = total = 0
    for model, evaluated_with in member_faces(scenario, member):
        names.add(model.face.name)
        bounds = model.bounds(evaluated_with)
        for _ in range(20):
            free = [rng.uniform(lo, hi) for lo, hi in bounds]
            state = model.point(np.array(free), evaluated_with)
            q = np.array(polar_to_cartesian(state["rho"], state["theta"], state["phi"]))
            u_L, w_L = rng.uniform(-1, 1), rng.uniform(-0.5, 0.5)
            c0, c1, c2, b_u, b_w = (
                float(v) for v in model.parts(*free, *scenario_vector(evaluated_with))
            )
            k1, k2 = scenario.gains.k1, scenario.gains.k2
            predicted = c0 + k1 * c1 + k2 * c2 + b_u * u_L + b_w * w_L
            qdot = np.array([float(v) for v in rhs(*q, u_L, w_L, *params)])
            fd = (
                _h_of_face(model.face.name, member, q + FD_STEP * qdot)
                - _h_of_face(model.face.name, member, q - FD_STEP * qdot)
            ) / (2 * FD_STEP)
            total += 1
            if math.isfinite(predicted) and abs(predicted) < 1e3:  # not at the field centre
                checked += 1
                assert predicted == pytest.approx(fd, abs=FD_ATOL, rel=FD_ATOL)
    assert names == {"side+", "side-", "collision", "front", "cap+", "cap-"}
    assert checked >= 0.9 * total


def test_members_must_lie_inside_k() -> None:
    scenario = formation_k15()
    whole = full_member(scenario)
    for name, value in (
        ("alpha", whole.alpha * 1.01),
        ("front", whole.front * 1.01),
        ("cap", whole.cap * 1.01),
        ("rho_lo", whole.rho_lo * 0.9),
    ):
        with pytest.raises(ParameterError, match=f"member.{name}"):
            member_faces(scenario, dataclasses.replace(whole, **{name: value}))


def test_k_volume_against_monte_carlo() -> None:
    scenario = formation_k15()
    rng = np.random.default_rng(11)
    L = scenario.sensor.L_s
    x, y = rng.uniform(-L, L, (2, VOLUME_SAMPLES))
    beta = rng.uniform(-math.pi, math.pi, VOLUME_SAMPLES)
    h = np.max(np.array(constraint_values()(x, y, beta, *scenario_vector(scenario))), axis=0)
    p = float(np.mean(h <= 0.0))
    box = (2 * L) ** 2 * 2 * math.pi
    sigma = math.sqrt(p * (1 - p) / VOLUME_SAMPLES) * box
    assert abs(k_volume(scenario) - p * box) <= VOLUME_SIGMAS * sigma


def test_inner_boxes_lie_in_their_members_and_k() -> None:
    """Every box corner (and a dense set of inner points) is in a member and in K."""
    scenario = formation_k15()
    whole = full_member(scenario)
    members = [
        Member(whole.alpha, whole.front, 4.8, whole.rho_lo),
        Member(
            whole.alpha * 0.8, whole.front, whole.front / math.cos(whole.alpha * 0.8), whole.rho_lo
        ),
    ]
    boxes = inner_boxes(members, whole.alpha, cells=50)
    assert sum(b.volume() for b in boxes) <= k_volume(scenario)
    rng = np.random.default_rng(5)
    for box in boxes:
        for _ in range(5):
            rho = rng.uniform(box.rho_lo, box.rho_hi)
            phi = rng.uniform(box.phi_lo, box.phi_hi)
            assert any(in_member(m, rho, phi, tol=-1e-12) for m in members)
            q = polar_to_cartesian(rho, rng.uniform(-math.pi, math.pi), phi)
            h = constraint_values()(*q, *scenario_vector(scenario))
            assert max(float(v) for v in h) <= 1e-12


def test_full_member_of_a_certified_scenario_is_certified() -> None:
    scenario = default_scenario()
    assert certify_member(scenario, full_member(scenario)).verdict is Verdict.CERTIFIED


def test_front_corner_member_of_k15_is_refuted_and_a_capped_one_certified() -> None:
    scenario = formation_k15()
    whole = full_member(scenario)
    assert certify_member(scenario, whole).verdict is Verdict.REFUTED
    capped = dataclasses.replace(whole, cap=4.8)
    assert certify_member(scenario, capped).verdict is Verdict.CERTIFIED


def test_member_faces_cover_the_member_boundary_at_the_junctions() -> None:
    """The front piece and the cap both reach the exact junction acos(D'/R') (50 digits), and
    the side faces reach the corner rho = min(R', D'/cos alpha')."""
    import mpmath

    scenario = formation_k15()
    member = Member(math.radians(29.0), 4.3, 4.75, 0.6)
    with mpmath.workdps(50):
        junction = mpmath.acos(mpmath.mpf(member.front) / mpmath.mpf(member.cap))
        corner = min(mpmath.mpf(member.cap), mpmath.mpf(member.front) / mpmath.cos(member.alpha))
    faces = {m.face.name: m.bounds(sc) for m, sc in member_faces(scenario, member)}
    names = {m.face.name: m for m, _ in member_faces(scenario, member)}
    front_phi = faces["front"][[str(v) for v in names["front"].free].index("phi")]
    cap_phi = faces["cap+"][[str(v) for v in names["cap+"].free].index("phi")]
    assert front_phi[1] >= junction and cap_phi[0] <= junction
    assert cap_phi[1] >= member.alpha
    side_rho = faces["side+"][[str(v) for v in names["side+"].free].index("rho")]
    assert side_rho[1] >= corner and side_rho[0] <= member.rho_lo


def test_chamfer_member_geometry_and_boxes() -> None:
    """The polyline passes through its vertices, is continuous and convex, lies inside K;
    every inner box of a chamfered member lies in it (dense points, no tolerance)."""
    from viscert.reachability.family import chamfer_member

    scenario = formation_k15()
    D, alpha = scenario.sensor.front_distance, scenario.sensor.alpha
    angles = np.linspace(0.47, alpha, 7)
    depths = 0.02 * ((angles - 0.47) / (alpha - 0.47)) ** 2
    member = chamfer_member(scenario, alpha, angles, depths, 0.5)
    for a, g in zip(angles, depths, strict=True):
        assert math.isclose(member.rho_max(a) * math.cos(a), D - g, rel_tol=0, abs_tol=1e-12)
    tilts = [c for c, _, _, _ in member.chamfer]
    assert tilts == sorted(tilts)  # convex: the normal turns outward toward the side
    rng = np.random.default_rng(5)
    for box in inner_boxes([member], alpha):
        for _ in range(20):
            rho = rng.uniform(box.rho_lo, box.rho_hi)
            phi = rng.uniform(box.phi_lo, box.phi_hi)
            assert in_member(member, rho, phi, tol=0.0), (box, rho, phi)
            assert rho * math.cos(phi) <= D


def test_chamfered_member_faces_are_certified_and_cover_its_boundary() -> None:
    """A chamfer 12 mm deep at the k1 = 1.5 corner is certified invariant, while the same
    family member without a chamfer (full front) is not."""
    from viscert.reachability.family import chamfer_member

    scenario = formation_k15()
    alpha = scenario.sensor.alpha
    angles = np.linspace(0.475, alpha, 5)
    member = chamfer_member(
        scenario, alpha, angles, 0.012 * ((angles - 0.475) / (alpha - 0.475)) ** 2, 0.5
    )
    names = [m.face.name for m, _ in member_faces(scenario, member)]
    assert names.count("chamfer+") == names.count("chamfer-") == len(member.chamfer) == 4
    assert certify_member(scenario, member).verdict is Verdict.CERTIFIED
    flat = full_member(scenario)
    assert certify_member(scenario, flat).verdict is not Verdict.CERTIFIED
