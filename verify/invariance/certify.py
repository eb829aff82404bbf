"""The certifier: sampling (falsifier) and interval branch and bound, behind one function.

``certify(scenario, method=...)`` looks ``method`` up in the registry
:data:`viscert.invariance.methods.METHODS` (which runs the engines below through
:func:`run_sampling`, :func:`run_interval`, :func:`run_auto`, or the SOS package) and returns a
:class:`viscert.invariance.certificate.Certificate`:

- ``"sampling"``: the dense falsifier only; REFUTED (checked counterexample) or UNKNOWN,
  never CERTIFIED.
- ``"interval"``: :func:`viscert.invariance.branch_and_bound.bound_face` on every face; CERTIFIED
only
  if every face is, REFUTED if any face is, else UNKNOWN.
- ``"auto"``: sampling first (cheap), the interval method only if sampling found nothing.

A counterexample is reported only when hdot > 0 STRICTLY is proved at it in arb
(:mod:`viscert.invariance.refutation`); a point with hdot = 0 within arb precision makes the
face UNKNOWN, with that reason ((13) is sufficient, not necessary). Every counterexample is
simulated (:mod:`viscert.invariance.simulate`).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Sequence
from types import ModuleType

import numpy as np
from viscert.invariance.certificate import Certificate, Counterexample, FaceResult, Verdict
from viscert.invariance.margin_enclosure import model_programs
from viscert.invariance.methods import MethodName, method_named
from viscert.invariance.options import MethodOptions, Progress
from viscert.invariance.refutation import (
    PointProof,
    clip_to_face,
    prove_point,
    strict_counterexample,
    touch_reason,
)
from viscert.invariance.sampling import (
    DEFAULT_GRID,
    FaceSample,
    falsify,
    model_for,
)
from viscert.models.errors import ParameterError
from viscert.models.numeric_forms import FaceModel, scenario_face_models, scenario_vector
from viscert.models.parameters import LawKind, Scenario

SAMPLING_ARITHMETIC = "float64 sampling (not a proof)"
#: Box budget per face of the interval method.
DEFAULT_MAX_BOXES = 200_000
#: Refuted faces whose counterexample is simulated before settling on one that only touches.
SIMULATED_CANDIDATES = 4
#: How close the field centre's range must come to a face's range to lie on it.
CENTRE_TOL = 1e-12
#: Points of a face coordinate at which a face's fixed range rho(phi) is evaluated.
CENTRE_SCAN = 257


def certify(
    scenario: Scenario,
    *,
    method: str = MethodName.AUTO,
    grid: int = DEFAULT_GRID,
    max_boxes: int = DEFAULT_MAX_BOXES,
    random_points: int = 0,
    seed: int = 0,
    progress: Progress | None = None,
) -> Certificate:
    """Certify, refute or leave undecided that F keeps L in view on all of dK.

    Parameters
    ----------
    scenario : the parameter set; its law and ``include_collision`` select the faces.
    method : a name of :data:`viscert.invariance.methods.METHODS`: "auto", "sampling",
        "interval" or "sos" (the line-of-sight laws only: else ParameterError "law"); anything
        else: ParameterError "method". A scenario whose time model is not all zero (sampled
        control, latency, noise) goes to :mod:`viscert.invariance.sampled_data` (not "sos":
        ParameterError naming the first non-zero time field).
    grid : sampling points per free coordinate of a face (>= 2).
    max_boxes : box budget per face of the interval method (>= 1).
    random_points, seed : extra seeded random samples per face.
    progress : called with (stage, count) as faces are done; never prints by itself.
    """
    chosen = method_named(method)
    if isinstance(grid, bool) or not isinstance(grid, int) or grid < 2:
        raise ParameterError("grid", grid, "an integer >= 2")
    if isinstance(max_boxes, bool) or not isinstance(max_boxes, int) or max_boxes < 1:
        raise ParameterError("max_boxes", max_boxes, "an integer >= 1")
    expected = chosen.applies_to(scenario)
    if expected is not None:
        raise ParameterError("law", scenario.law.kind.value, expected)
    options = MethodOptions(
        grid=grid, max_boxes=max_boxes, random_points=random_points, seed=seed, progress=progress
    )
    if not scenario.time.continuous:  # sampled control, latency or noise: its own argument
        from viscert.invariance.sampled_data import run_sampled

        cert = run_sampled(scenario, options, str(chosen.name))
        return dataclasses.replace(cert, extra={**cert.extra, "requested_method": str(chosen.name)})
    cert = chosen.run(scenario, options=options)
    return dataclasses.replace(cert, extra={**cert.extra, "requested_method": str(chosen.name)})


def run_sampling(scenario: Scenario, options: MethodOptions) -> Certificate:
    """The "sampling" method: the dense falsifier only (REFUTED or UNKNOWN)."""
    return _by_sampling(
        scenario, options.grid, options.random_points, options.seed, options.progress, {}
    )


def run_interval(scenario: Scenario, options: MethodOptions) -> Certificate:
    """The "interval" method: branch and bound on every face."""
    return _interval_or_sampling(scenario, options, None, {})


def run_auto(scenario: Scenario, options: MethodOptions) -> Certificate:
    """The "auto" method: sampling first, the interval method if sampling refuted nothing."""
    sampled = run_sampling(scenario, options)
    if sampled.verdict is Verdict.REFUTED:
        return sampled
    extra: dict[str, object] = {
        "sampling": {
            "points": sum(f.boxes for f in sampled.faces),
            "margin": sampled.margin,
            "grid": options.grid,
        }
    }
    return _interval_or_sampling(scenario, options, sampled, extra)


def _interval_or_sampling(
    scenario: Scenario,
    options: MethodOptions,
    sampled: Certificate | None,
    extra: dict[str, object],
) -> Certificate:
    """The interval verdict, or the sampling one (saying why) if the engine is missing."""
    try:
        branch_and_bound = importlib.import_module("viscert.invariance.branch_and_bound")
    except ModuleNotFoundError as err:  # the interval engine is not installed: say so
        if sampled is None:
            sampled = run_sampling(scenario, options)
        if sampled.verdict is Verdict.REFUTED:
            return sampled
        reason = f"interval method unavailable ({err}); {sampled.reason}"
        return dataclasses.replace(sampled, reason=reason)
    return _by_interval(branch_and_bound, scenario, options.max_boxes, options.progress, extra)


# --------------------------------------------------------------------------- sampling
def _by_sampling(
    scenario: Scenario,
    grid: int,
    random_points: int,
    seed: int,
    progress: Progress | None,
    extra: dict[str, object],
) -> Certificate:
    samples = falsify(
        scenario, grid=grid, random_points=random_points, seed=seed, progress=progress
    )
    faces = tuple(_sample_result(scenario, sample) for sample in samples)
    refuted = [f for f, smp in zip(faces, samples, strict=True) if f.verdict is Verdict.REFUTED]
    margin = max(smp.margin for smp in samples)
    if not refuted:
        reason = (
            f"no sampled point has hdot > 0 proved (largest sampled hdot {margin:.6g}); "
            "sampling is not a proof"
        )
        reason = _touch_prefix(faces, reason)
        return _certificate(
            scenario,
            Verdict.UNKNOWN,
            margin,
            "sampling",
            faces,
            None,
            _with_centre(scenario, reason),
            extra,
        )
    cex = _checked_counterexample(scenario, refuted)
    reason = _refutation_reason(cex, "sampled")
    return _certificate(
        scenario,
        Verdict.REFUTED,
        margin,
        "sampling",
        faces,
        cex,
        _with_centre(scenario, reason),
        extra,
    )


def _sample_result(scenario: Scenario, sample: FaceSample) -> FaceResult:
    """A face's sampling outcome: REFUTED only when arb proves hdot > 0 at its worst sample.

    A worst sample with float margin >= 0 where arb cannot exclude hdot = 0 leaves the face
    UNKNOWN with the touch reason.
    """
    model = model_for(scenario, sample.face)
    proof = _point_proof(scenario, model, sample.free) if sample.margin >= 0.0 else None
    refutes = proof is not None and proof.refutes
    names = list(model.free_names)
    touch = "" if proof is None or not proof.touches else touch_reason(sample.face, names, proof)
    note = touch or f"worst sample at {_coords(sample.free)}"
    return FaceResult(
        name=sample.face,
        constraint=sample.constraint,
        verdict=Verdict.REFUTED if refutes else Verdict.UNKNOWN,
        margin=sample.margin,
        boxes=sample.points,
        seconds=sample.seconds,
        counterexample=strict_counterexample(model, scenario, proof)
        if proof is not None and refutes
        else None,
        note=note,
        touch=touch,
    )


def _point_proof(scenario: Scenario, model: FaceModel, free: Sequence[float]) -> PointProof | None:
    """The arb proof at ``free`` moved onto the face (None: the face has no float point)."""
    on_face = clip_to_face(model.face, free, scenario_vector(scenario))
    if on_face is None:
        return None
    programs = model_programs(model, scenario.leader.forward_only)
    return prove_point(
        programs,
        on_face,
        scenario_vector(scenario),
        scenario.gains.k1,
        scenario.gains.k2,
        scenario.leader,
    )


def _touch_prefix(faces: Sequence[FaceResult], reason: str) -> str:
    """``reason`` after the first face's hdot = 0 note, if any face has one."""
    touched = [f.touch for f in faces if f.touch]
    return reason if not touched else f"{touched[0]}; {reason}"


def _coords(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:.12g}" for v in values) + ")"


# --------------------------------------------------------------------------- interval
def _by_interval(
    branch_and_bound: ModuleType,
    scenario: Scenario,
    max_boxes: int,
    progress: Progress | None,
    extra: dict[str, object],
) -> Certificate:
    faces = []
    for model in scenario_face_models(scenario):
        faces.append(
            branch_and_bound.bound_face(
                model, scenario, max_boxes=max_boxes, progress=_face_progress(progress, model)
            )
        )
    arithmetic = str(branch_and_bound.ARITHMETIC)
    margin = max(f.margin for f in faces)
    refuted = [f for f in faces if f.verdict is Verdict.REFUTED and f.counterexample is not None]
    if refuted:
        cex = _checked_counterexample(scenario, refuted)
        reason = _with_centre(scenario, _refutation_reason(cex, "interval search found"))
        return _certificate(
            scenario,
            Verdict.REFUTED,
            margin,
            "interval",
            tuple(faces),
            cex,
            reason,
            extra,
            arithmetic,
        )
    if all(f.verdict is Verdict.CERTIFIED for f in faces):
        reason = f"every box of every face has upper bound < 0 (largest {margin:.6g})"
        return _certificate(
            scenario,
            Verdict.CERTIFIED,
            margin,
            "interval",
            tuple(faces),
            None,
            reason,
            extra,
            arithmetic,
        )
    open_faces = ", ".join(f.name for f in faces if f.verdict is not Verdict.CERTIFIED)
    reason = _touch_prefix(faces, f"boxes left undecided on: {open_faces}")
    reason = _with_centre(scenario, reason)
    return _certificate(
        scenario, Verdict.UNKNOWN, margin, "interval", tuple(faces), None, reason, extra, arithmetic
    )


def _face_progress(progress: Progress | None, model: FaceModel) -> Callable[[int], None] | None:
    if progress is None:
        return None
    name = model.name

    def report(boxes: int) -> None:
        progress(f"interval {name}", boxes)

    return report


# --------------------------------------------------------------------------- shared
def _checked_counterexample(scenario: Scenario, refuted: Sequence[FaceResult]) -> Counterexample:
    """The simulated counterexample of the refuted face with the largest hdot.

    A point next to a switching surface of (12a) may leave K by less than LEAVE_TOL before
    the switch; then the next refuted faces are tried (up to SIMULATED_CANDIDATES) and the
    first whose trajectory leaves K is reported, else the worst one with its status.
    """
    # scipy (the simulator's integrator) is imported only when there is something to simulate.
    from viscert.invariance.simulate import simulate_counterexample

    ranked = sorted(
        (f.counterexample for f in refuted if f.counterexample is not None),
        key=lambda c: -c.hdot,
    )
    if not ranked:
        raise ValueError("counterexample: got none, expected one per refuted face")
    tried = []
    for cex in ranked[:SIMULATED_CANDIDATES]:
        simulation = simulate_counterexample(scenario, cex)
        candidate = dataclasses.replace(cex, simulation=simulation)
        if simulation["leaves_K"]:
            return candidate
        tried.append(candidate)
    return tried[0]


def _refutation_reason(cex: Counterexample, how: str) -> str:
    sim = cex.simulation or {}
    proved = "" if cex.hdot_lower is None else f" (arb: hdot >= {cex.hdot_lower:.6g})"
    if sim.get("leaves_K"):
        outcome = f"the closed loop leaves K at t = {sim['t_exit']:.3g} s"
    else:
        outcome = f"the closed loop {sim.get('status', 'was not simulated')}"
    return (
        f"{how} point on face {cex.face} with hdot = {cex.hdot:.6g} > 0{proved} under the "
        f"worst leader input {list(cex.v_L)}; simulated from it, {outcome}"
    )


def field_centre_faces(scenario: Scenario) -> tuple[str, ...]:
    """The faces of dK that contain the fixed law's field centre (empty for other laws).

    The centre r_d_vec = -r_d (cos gamma, sin gamma) has range rho = r_d; any bearing phi is
    reached by choosing beta and theta is free on every face, so the centre lies on a face
    iff the face's range set contains r_d. Checked numerically from the face bounds: always
    the side faces (2 r_0 <= r_d < L_s), the collision face (and its corners) iff r_d = 2 r_0.
    """
    if scenario.law.kind is not LawKind.FIXED:
        return ()
    r_d = scenario.formation.r_d
    hits = []
    for model in scenario_face_models(scenario):
        if _range_gap(model, scenario, r_d) <= CENTRE_TOL * max(1.0, r_d):
            hits.append(model.name)
    return tuple(hits)


def _range_gap(model: FaceModel, scenario: Scenario, r_d: float) -> float:
    """Distance from r_d to the set of ranges rho of the face's points."""
    names = list(model.free_names)
    bounds = model.bounds(scenario)
    if "rho" in names:
        lo, hi = bounds[names.index("rho")]
        return max(lo - r_d, r_d - hi, 0.0)
    from viscert.models import symbols as s
    from viscert.models.codegen import to_numpy

    rho = dict(model.face.fixed)[s.rho]
    # The face coordinate rho depends on: phi, or a footprint edge's parameter (none: a corner).
    scan = [i for i, v in enumerate(model.free) if v is not s.theta]
    var = model.free[scan[0]] if scan else s.phi
    values = np.linspace(*bounds[scan[0]], CENTRE_SCAN) if scan else [0.0]
    fn = to_numpy([rho], (var, *s.SCENARIO))  # float-safe for a footprint's big rationals
    rhos = np.array([float(fn(p, *scenario_vector(scenario))[0]) for p in values])
    if rhos.min() <= r_d <= rhos.max():  # continuous in phi: r_d is attained
        return 0.0
    return float(np.min(np.abs(rhos - r_d)))


def _with_centre(scenario: Scenario, reason: str) -> str:
    faces = field_centre_faces(scenario)
    if not faces:
        return reason
    return (
        "fixed law: the field centre r_d_vec = -r_d (cos gamma, sin gamma) lies on dK "
        f"(faces {', '.join(faces)}); there F(r1) = 0 and varphidot grows like 1/|r1| with "
        "either sign as the approach direction turns, so sup hdot = +inf on those faces and "
        f"no gains certify this law on all of dK. {reason}"
    )


def _certificate(
    scenario: Scenario,
    verdict: Verdict,
    margin: float,
    method: str,
    faces: tuple[FaceResult, ...],
    cex: Counterexample | None,
    reason: str,
    extra: dict[str, object],
    arithmetic: str = SAMPLING_ARITHMETIC,
) -> Certificate:
    return Certificate(
        verdict=verdict,
        margin=float(margin),
        method=method,
        arithmetic=arithmetic,
        faces=faces,
        scenario=scenario,
        counterexample=cex,
        reason=reason,
        extra=dict(extra),
    )
