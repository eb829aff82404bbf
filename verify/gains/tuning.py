"""Gain tuning: the gains with the largest proved margin, under actuator and ultimate-set limits.

The convex program (cvxpy + Clarabel, :mod:`viscert.gains.lp`): maximise delta subject to
worst-case hdot <= -delta at every sampled point of dK (affine in k1, k2), the actuator
limits |u_F| <= u_FM, |w_F| <= w_FM at sampled points of K (affine in the gains too), and
invariance + attraction of a target ultimate set U kept clear of the collision disc and of
dK (its faces give affine cuts as well). The sampled program is only a proposal: the chosen
gains are then re-certified on dK, the actuator limits are proved over all of K and the
ultimate set is certified, each with the sound interval branch-and-bound.

The tuned gains keep a stated margin from every limit they are proved against. Actuators:
the program asks |u_F| <= (1 - LIMIT_MARGIN) u_FM (and w_F alike) while the proofs are
against u_FM, w_FM themselves; without it the optimum sits exactly on a limit (k1 =
(u_FM - u_LM) / (L_s - r_d) for the speed limit), where a proof can only touch it, and
float noise decides the verdict. Ultimate set: the program asks invariance of a target box
that fills only ULTIMATE_FILL of the room between the collision disc and dK, the limit the
certified U is proved against, so the margin there is 1 - ULTIMATE_FILL of that room.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from viscert.gains.cuts import Cuts, counterexample_cut, model_cuts, sample_cuts
from viscert.gains.lp import LPResult, LPStatus
from viscert.gains.polygon import FloatArray
from viscert.gains.region import DEFAULT_K1_MAX, DEFAULT_K2_MAX
from viscert.invariance.certificate import Certificate, FaceResult, Verdict
from viscert.invariance.ultimate import SUPPORTED, UltimateSet, certify_ultimate
from viscert.models.actuation import region_and_split
from viscert.models.errors import ParameterError
from viscert.models.numeric import FaceModel, face_model, split_model
from viscert.models.parameters import Gains, Scenario
from viscert.models.ultimate import attraction_shells, ultimate_faces

#: Grid of the actuator and ultimate-set cuts (about grid^2 points per region).
TUNE_GRID = 48
#: Fraction of the room inside K that the target ultimate set may use.
ULTIMATE_FILL = 0.5
#: Rounds of re-certification (each refutation adds a cut).
MAX_TUNE_ROUNDS = 8
#: A sampled program margin is backed off by this factor before certification.
MARGIN_BACKOFF = 0.98
#: Relative margin kept from the actuator limits u_FM, w_FM (module docstring).
LIMIT_MARGIN = 1e-3


@dataclass(frozen=True)
class TuneResult:
    """The chosen gains, what was proved about them, and the constraints they met."""

    k1: float
    k2: float
    margin: float
    certificate: Certificate
    ultimate: UltimateSet | None
    actuators: tuple[FaceResult, ...]
    constraints: tuple[str, ...]
    lp_margin: float
    rounds: int
    #: Per constraint group, the gains its sampled cuts allow (a polygon; for plots), the
    #: actuator and ultimate-set groups at their limits (without the margin).
    allowed: tuple[tuple[str, tuple[tuple[float, float], ...]], ...] = ()
    #: The relative margin kept from the actuator limits (:data:`LIMIT_MARGIN`).
    limit_margin: float = LIMIT_MARGIN
    #: The share of the room the target ultimate box may fill (:data:`ULTIMATE_FILL`).
    ultimate_fill: float = ULTIMATE_FILL

    @property
    def eps_r(self) -> float | None:
        return None if self.ultimate is None else self.ultimate.eps_r


def _groups(
    scenario: Scenario, u_FM: float | None, w_FM: float | None, margin: float = LIMIT_MARGIN
) -> dict[str, Cuts]:
    """Cut groups by the constraint they express (the name used in error messages).

    The visibility group first, then :func:`limit_groups` with ``margin``.
    """
    groups: dict[str, Cuts] = {"visibility (hdot < 0 on dK)": sample_cuts(scenario)}
    groups.update(limit_groups(scenario, u_FM, w_FM, margin))
    return groups


def limit_groups(
    scenario: Scenario, u_FM: float | None, w_FM: float | None, margin: float
) -> dict[str, Cuts]:
    """Cuts of the actuator limits, each tightened to (1 - margin) x limit (``margin`` = 0:
    the limits themselves), and of the target ultimate box (:func:`ultimate_target`)."""
    kind = scenario.law.kind
    groups: dict[str, Cuts] = {}
    for which, limit in (("u_F", u_FM), ("w_F", w_FM)):
        if limit is None:
            continue
        models = tuple(
            limit_model(scenario, which, sign, limit * (1.0 - margin), f"|{which}|<= {sign:+d}")
            for sign in (1, -1)
        )
        groups[f"actuator limit |{which}| <= {limit:g}"] = model_cuts(models, scenario, TUNE_GRID)
    target = ultimate_target(scenario)
    if target is not None:
        faces = ultimate_faces(*target) + attraction_shells(*target)
        models = tuple(face_model(kind, f) for f in faces)
        groups["ultimate set clear of the collision disc and dK"] = model_cuts(
            models, scenario, TUNE_GRID
        )
    return groups


def limit_polygons(
    scenario: Scenario,
    u_FM: float | None,
    w_FM: float | None,
    box: tuple[float, float],
) -> tuple[tuple[str, tuple[tuple[float, float], ...]], ...]:
    """Per actuator / ultimate-set limit, the gains its sampled cuts allow (for plots)."""
    groups = limit_groups(scenario, u_FM, w_FM, 0.0)
    return tuple((name, _allowed_polygon(cuts, box)) for name, cuts in groups.items())


def limit_model(scenario: Scenario, which: str, sign: int, limit: float, name: str) -> FaceModel:
    """The model of ``sign * which <= limit`` over K: the paper's K, or the polar box of the
    scenario's footprint (a superset of its K)."""
    footprint = scenario.footprint
    region, split = region_and_split(
        scenario.law.kind,
        which,
        sign,
        limit,
        footprint,
        footprint_rho_lo(scenario),
        scenario.include_collision,
    )
    return split_model(dataclasses.replace(region, name=name), split)


def footprint_rho_lo(scenario: Scenario) -> float:
    """The least range of a footprint's K: 2 r_0 when the collision face cuts it at the apex,
    else (a float below) the footprint's minimum range (0 when F is a vertex)."""
    footprint = scenario.footprint
    if footprint is None or scenario.collision_mode == "apex":
        return 2.0 * scenario.formation.r_0
    near = math.sqrt(footprint.min_range_squared())
    return math.nextafter(math.nextafter(near, 0.0), 0.0)  # below the true minimum


def ultimate_target(scenario: Scenario) -> tuple[float, float] | None:
    """The largest ultimate box the tuner accepts: half of the room inside K."""
    if scenario.law.kind not in SUPPORTED:
        return None
    r_d, r_0 = scenario.formation.r_d, scenario.formation.r_0
    if scenario.footprint is not None:
        return _footprint_target(scenario)
    phi_t = ULTIMATE_FILL * scenario.sensor.alpha
    room = min(r_d - 2 * r_0, scenario.sensor.front_distance - r_d)
    if room <= 0.0:
        return None
    return phi_t, ULTIMATE_FILL * room


def _footprint_target(scenario: Scenario) -> tuple[float, float] | None:
    """The target box for a footprint: inside the largest disc about (r_d, 0) in the polygon.

    With R the distance from (r_d, 0) to the nearest edge line, e_u = FILL min(R, r_d - 2 r_0)
    and phi_t = FILL times the largest bearing at which the box's far corner (r_d + e_u at
    phi_t) stays within R of (r_d, 0): the box lies in the disc, the disc in the polygon.
    """
    footprint = scenario.footprint
    if footprint is None:
        return None
    r_d, r_0 = scenario.formation.r_d, scenario.formation.r_0
    reach = min(
        (float(c) - float(n[0]) * r_d) / math.hypot(float(n[0]), float(n[1]))
        for n, c in footprint.edges()
    )
    e_u = ULTIMATE_FILL * min(reach, r_d - 2 * r_0)
    if e_u <= 0.0:
        return None
    far = r_d + e_u
    cos_phi = (far**2 + r_d**2 - reach**2) / (2.0 * r_d * far)
    return ULTIMATE_FILL * math.acos(min(1.0, max(-1.0, cos_phi))), e_u


def _solve(rows: FloatArray, margin_coef: FloatArray, box: tuple[float, float]) -> LPResult:
    from viscert.gains.lp import solve_lp

    return solve_lp(
        np.array([0.0, 0.0, -1.0]),
        rows,
        np.zeros(2),
        np.array(box),
        extra_var=True,
        extra_coef=margin_coef,
    )


def _stack(groups: dict[str, Cuts]) -> tuple[FloatArray, FloatArray]:
    """Rows (a1, a2, b) and the delta coefficient: 1 on dK cuts, 0 on the others."""
    rows, coef = [], []
    for name, cuts in groups.items():
        rows.append(cuts.rows)
        coef.append(np.full(len(cuts), 1.0 if name.startswith("visibility") else 0.0))
    return np.vstack(rows), np.concatenate(coef)


def _infeasible_reason(groups: dict[str, Cuts], box: tuple[float, float]) -> str:
    """Name the first constraint group whose addition leaves no gains."""
    included: dict[str, Cuts] = {}
    for name, cuts in groups.items():
        included[name] = cuts
        rows, coef = _stack(included)
        res = _solve(rows, coef, box)
        if res.status is LPStatus.INFEASIBLE or (res.x is not None and res.x[2] <= 0.0):
            return name
    return "the constraints together"


def tune(
    scenario: Scenario,
    *,
    k1_max: float = DEFAULT_K1_MAX,
    k2_max: float = DEFAULT_K2_MAX,
    u_FM: float | None = None,
    w_FM: float | None = None,
    progress: Callable[[str], None] | None = None,
    finish: bool = True,
) -> TuneResult:
    """Gains maximising the proved margin; raises ParameterError when none exist.

    ``finish=False`` leaves out the actuator and ultimate-set proofs of the chosen gains
    (``actuators`` empty, ``ultimate`` None): for a caller that proves its own
    (:mod:`viscert.gains.sampled_tuning`).
    """
    from viscert.invariance.certify import certify

    for name, value in (("u_FM", u_FM), ("w_FM", w_FM)):
        if value is not None and not (math.isfinite(value) and value > 0.0):
            raise ParameterError(name, value, "a finite number > 0")
    say = progress or (lambda _msg: None)
    box = (float(k1_max), float(k2_max))
    say("sampling cuts")
    groups = _groups(scenario, u_FM, w_FM)
    rounds = 0
    key = "visibility (hdot < 0 on dK)"
    while True:
        rows, coef = _stack(groups)
        res = _solve(rows, coef, box)
        if res.status is not LPStatus.OPTIMAL or res.x is None or res.x[2] <= 0.0:
            name = _infeasible_reason(groups, box)
            raise ParameterError("gains", "none", f"gains in the box satisfying {name}")
        k1, k2, lp_margin = (float(v) for v in res.x)
        rounds += 1
        say(f"round {rounds}: certifying k1 = {k1:.6g}, k2 = {k2:.6g}")
        candidate = dataclasses.replace(scenario, gains=Gains(k1, k2))
        cert = certify(candidate, method="interval")
        if cert.verdict is Verdict.CERTIFIED or rounds >= MAX_TUNE_ROUNDS:
            break
        cx = cert.counterexample
        if cert.verdict is not Verdict.REFUTED or cx is None:
            break
        groups[key] = groups[key].extend(counterexample_cut(scenario, cx))
    actuators: tuple[FaceResult, ...] = ()
    ultimate = None
    if finish:
        actuators = prove_actuator_limits(candidate, u_FM, w_FM, progress=say)
        say("certifying the ultimate set")
        ultimate = certify_ultimate(candidate)
    constraints = tuple(groups)
    return TuneResult(
        k1=k1,
        k2=k2,
        margin=cert.margin,
        certificate=cert,
        ultimate=ultimate,
        actuators=actuators,
        constraints=constraints,
        lp_margin=lp_margin,
        rounds=rounds,
        allowed=(
            ("visibility (hdot < 0 on dK)", _allowed_polygon(groups[key], box)),
            *limit_polygons(scenario, u_FM, w_FM, box),
        ),
    )


def prove_actuator_limits(
    scenario: Scenario,
    u_FM: float | None,
    w_FM: float | None,
    *,
    progress: Callable[[str], None] | None = None,
) -> tuple[FaceResult, ...]:
    """Interval B&B proofs of +-u_F <= u_FM and +-w_F <= w_FM over all of K (None: no limit).

    Each result is CERTIFIED only if the bound holds for every state of K and every leader
    input of ``scenario``'s box, with ``scenario``'s gains.
    """
    from viscert.invariance.branch_and_bound import bound_face

    say = progress or (lambda _msg: None)
    out = []
    for which, limit in (("u_F", u_FM), ("w_F", w_FM)):
        if limit is None:
            continue
        for sign in (1, -1):
            say(f"proving |{which}| <= {limit:g}")
            name = f"{'+' if sign > 0 else '-'}{which} <= {limit:g}"
            model = limit_model(scenario, which, sign, limit, name)
            quantity = f"{'+' if sign > 0 else '-'}{which} - {limit:g}"
            why = "the limit is met with equality, not exceeded"
            out.append(bound_face(model, scenario, quantity=quantity, why=why))
    return tuple(out)


def _allowed_polygon(cuts: Cuts, box: tuple[float, float]) -> tuple[tuple[float, float], ...]:
    """The part of the box that a group's sampled cuts allow (outer estimate, for plots)."""
    from viscert.gains.polygon import box_polygon, intersect, tightest_per_direction

    rows = cuts.rows
    norm = np.hypot(rows[:, 0], rows[:, 1])
    keep = norm > 0.0
    rows = tightest_per_direction(rows[keep] / norm[keep, None])
    polygon = intersect(box_polygon((0.0, 0.0), box), rows)
    return tuple((float(a), float(b)) for a, b in polygon)
