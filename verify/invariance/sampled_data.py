"""The sampled-data certificate: the follower a robot runs (period T_S, latency TAU, noise).

The continuous-time certificate proves hdot_k < 0 on dK for the command law(q) *at the
current state*. A sampled follower applies, at time t, the command c = law(q(t_k) + e)
computed from the measurement at its last sample t_k <= t - TAU, held until the next one,
with a measurement error |e_rho| <= E_R, |e_phi| <= E_PHI. So its command is *not* law(q(t)):
the CT proof says nothing about it (the command lags by up to TAU + T_S and is noisy).

**The argument** (for ``los`` and ``los-measured``; the law's command depends on the measured
range rho, bearing phi and, for the ``los`` feed-forward, on theta and v_L at the sample):

1. *Speed bound.* Over (a box cover of) K and every admissible command, |rho_dot| <= V_rho and
   |phi_dot| <= V_phi (interval arithmetic on the plant (7) with the command enclosed over all
   measurements of states of K, inflated by the noise). phi does not wrap in K (|phi| < pi/2).
2. *Reach-back.* Let t* be the first time the trajectory leaves K, so q(t*) = q* is on dK and
   q([0, t*]) lies in K. The command in effect at t in [t*, t* + eps) was computed from the
   state at a sample time s in [t - TAU - T_S, t]. If s <= t*, the path from q(s) to q* lies in
   K, so |rho(s) - rho*| <= V_rho (TAU + T_S) and |phi(s) - phi*| <= V_phi (TAU + T_S); if
   s > t* (no latency), |q(s) - q*| -> 0 as t -> t*, below the slack ETA > 0 added to both radii.
   Hence c(t) lies in C(q*) = law({rho* +- (V_rho (TAU + T_S) + E_R + ETA)} x
   {phi* +- (V_phi (TAU + T_S) + E_PHI + ETA)} [x theta, v_L anywhere, for the los feed-forward]).
3. *Proof on dK.* On every face, for every box, interval arithmetic encloses
   max over c in C(q), v_L in the leader box of hdot_k = grad h_k(q) . f(q, c, v_L) (affine in
   c and v_L: the plant parts of :func:`viscert.models.sampled.command_split` times the
   enclosure of the command set, plus the exact worst leader vertex), and proves it < 0. Every
   float-proved box is proved again in arb.
4. *Conclusion.* At t* every active constraint k has hdot_k <= -delta < 0 for every command in
   C(q*); hdot_k is continuous in q uniformly over the bounded command and leader sets, so
   h_k(q(t)) < 0 on (t*, t* + eps) and inactive constraints stay < 0: q stays in K past t*,
   contradicting its definition. So K is invariant for every phase of the sampling, every
   leader input and every admissible error, provided the loop starts in K with a command
   computed from a measurement of a state of K (the hold before the first sample).

**Where it is conservative.** The speed bound is one constant over all of K (the 1/rho terms
make phi_dot largest at the collision face), not the local speed near q*; the command set is
the interval hull over the reach-back box, theta and (for ``los``) the sampled leader input
are free in the feed-forward; the reach-back box ignores that the path must stay in K. A
fixed-law field centre lies on dK: not covered here (unknown with the reason).

**Refutation.** Only with TAU = 0 (the sample can fall on the instant the state is on dK, and
the command is then law(q + e) for an admissible constant e): a face point where arb proves
hdot > 0 for one such e and one leader vertex. Otherwise a point whose command set already
makes the upper bound >= 0 stops the search: UNKNOWN, with that point as the reason (interval
enclosures are inclusion-monotone, so no finer box containing it could be proved).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from viscert.arithmetic.arb import float_upper
from viscert.arithmetic.interval import Interval, NumpyIntervals, point
from viscert.arithmetic.interval_codegen import run
from viscert.invariance.certificate import Certificate, Counterexample, FaceResult, Verdict
from viscert.invariance.options import MethodOptions
from viscert.invariance.refutation import clip_to_face
from viscert.invariance.sampled_enclosure import (
    SampledPrograms,
    Spread,
    arb_bound,
    float_bounds,
    sampled_programs,
    spread,
)
from viscert.models.numeric import (
    FaceModel,
    polar_to_cartesian,
    scenario_face_models,
    scenario_vector,
)
from viscert.models.parameters import LawKind, Scenario

ARITHMETIC = (
    "sampled-data argument (viscert.invariance.sampled_data): float64 intervals with outward "
    "rounding (speed bound, search) + arb ball re-check of every proved box (python-flint)"
)
#: Arb re-check: a box arb cannot prove is halved at most this many times.
ARB_SPLITS = 4
#: Floor of a box width when choosing the coordinate to split (avoids 0 / 0 on a flat box).
TINY_WIDTH = 1e-300
#: Boxes evaluated per vectorised round of the search.
BATCH = 4096


@dataclass
class _FaceSearch:
    """Branch and bound of one face under the sampled-data argument."""

    model: FaceModel
    scenario: Scenario
    spread: Spread
    max_boxes: int

    def run(self) -> FaceResult:
        start = time.perf_counter()
        programs = sampled_programs(self.scenario.law.kind, self.model)
        bounds = np.array(self.model.bounds(self.scenario), dtype=np.float64)
        scale = np.maximum(bounds[:, 1] - bounds[:, 0], TINY_WIDTH)
        todo = [(bounds[:, 0].copy(), bounds[:, 1].copy())]
        proved: list[tuple[np.ndarray, np.ndarray, tuple[float, float, float, float]]] = []
        boxes = 0
        while todo:
            batch, todo = todo[:BATCH], todo[BATCH:]
            lo = np.array([b[0] for b in batch])
            hi = np.array([b[1] for b in batch])
            boxes += len(batch)
            m, rho_m, phi_m = float_bounds(programs, self.scenario, self.spread, lo, hi)
            ok = m.hi < 0.0
            proved += [(lo[i], hi[i], _row(rho_m, phi_m, int(i))) for i in np.flatnonzero(ok)]
            open_rows = np.flatnonzero(~ok)
            if open_rows.size == 0:
                continue
            mids = 0.5 * (lo[open_rows] + hi[open_rows])
            at_mid = float_bounds(programs, self.scenario, self.spread, mids, mids)[0]
            worst = int(np.argmax(at_mid.hi))
            if not at_mid.hi[worst] < 0.0 or boxes + 2 * open_rows.size > self.max_boxes:
                return self._stuck(programs, mids[worst], float(at_mid.hi[worst]), boxes, start)
            for i in open_rows:
                todo += _halves(lo[i], hi[i], scale)
        return self._recheck(programs, proved, boxes, start)

    def _recheck(
        self, programs: SampledPrograms, proved: list, boxes: int, start: float
    ) -> FaceResult:
        """Prove every float-proved box again in arb (halving a few times if needed)."""
        margin = -math.inf
        for lo, hi, measured in proved:
            stack = [(lo, hi, 0)]
            while stack:
                a, b, depth = stack.pop()
                bound = arb_bound(programs, self.scenario, measured, a, b)
                upper = float_upper(bound.hi)
                if upper < 0.0:
                    margin = max(margin, upper)
                    continue
                if depth >= ARB_SPLITS:
                    note = f"arb could not re-prove the box {_box_text(a, b)}"
                    return self._result(Verdict.UNKNOWN, math.inf, boxes, start, note)
                stack += [(x, y, depth + 1) for x, y in _halves(a, b, b - a + TINY_WIDTH)]
        note = f"every box proved (float search, arb re-check); largest bound {margin:.6g}"
        return self._result(Verdict.CERTIFIED, margin, boxes, start, note)

    def _stuck(
        self, programs: SampledPrograms, mid: np.ndarray, upper: float, boxes: int, start: float
    ) -> FaceResult:
        """Refute at ``mid`` (TAU = 0, a point error) if arb proves hdot > 0, else UNKNOWN."""
        cex = self._refute(programs, mid) if self.scenario.time.latency == 0.0 else None
        if cex is not None:
            note = f"hdot > 0 proved at {_coords(mid)} with measurement error {cex.proof}"
            return self._result(Verdict.REFUTED, cex.hdot, boxes, start, note, cex)
        note = (
            f"at {_coords(mid)} the commands of the reach-back set allow hdot up to "
            f"{upper:.6g} >= 0 (or the box budget ran out): the sampled-data argument cannot "
            "prove this face"
        )
        return self._result(Verdict.UNKNOWN, math.inf, boxes, start, note)

    def _refute(self, programs: SampledPrograms, mid: np.ndarray) -> Counterexample | None:
        if self.scenario.law.kind is not LawKind.LOS_MEASURED:
            return None  # the los feed-forward's sampled v_L differs from the current one
        vector = scenario_vector(self.scenario)
        on_face = clip_to_face(self.model.face, tuple(float(v) for v in mid), vector)
        if on_face is None:
            return None
        t = self.scenario.time
        for e_r in (-t.range_noise, 0.0, t.range_noise):
            for e_phi in (-t.bearing_noise, 0.0, t.bearing_noise):
                m = arb_bound(programs, self.scenario, (0, 0, 0, 0), on_face, on_face, (e_r, e_phi))
                if m.lo > 0:
                    return self._counterexample(programs, on_face, (e_r, e_phi), m)
        return None

    def _counterexample(
        self, programs: SampledPrograms, free: Sequence[float], e: tuple[float, float], m: Any
    ) -> Counterexample:
        consts = [point(v) for v in scenario_vector(self.scenario)]
        parts, _ = run(programs.parts, NumpyIntervals, [*map(point, free), *consts])
        b_u, b_w = float(parts[3].lo), float(parts[4].lo)
        lead = self.scenario.leader
        u_L = (
            (lead.u_LM if b_u > 0 else 0.0) if lead.forward_only else math.copysign(lead.u_LM, b_u)
        )
        w_L = math.copysign(lead.w_LM, b_w)
        polar = self.model.point(np.asarray(free), self.scenario)
        x, y, beta = polar_to_cartesian(polar["rho"], polar["theta"], polar["phi"])
        lower = float(-float_upper(-m.lo))
        return Counterexample(
            face=self.model.face.name,
            constraint=self.model.face.constraint.value,
            q=(float(x), float(y), float(beta)),
            v_L=(u_L, w_L),
            hdot=lower,
            hdot_lower=lower,
            hdot_upper=float_upper(m.hi),
            face_point=tuple(zip((str(v) for v in self.model.free), free, strict=True)),
            proof=f"(e_rho, e_phi) = ({e[0] + 0.0:.9g} m, {e[1] + 0.0:.9g} rad), sampled at "
            "this instant (TAU = 0) and held; arb ball of hdot at the exact float point "
            "(python-flint)",
        )

    def _result(
        self,
        verdict: Verdict,
        margin: float,
        boxes: int,
        start: float,
        note: str,
        cex: Counterexample | None = None,
    ) -> FaceResult:
        return FaceResult(
            name=self.model.face.name,
            constraint=self.model.face.constraint.value,
            verdict=verdict,
            margin=margin,
            boxes=boxes,
            seconds=time.perf_counter() - start,
            counterexample=cex,
            note=note,
        )


def _row(rho_m: Interval, phi_m: Interval, i: int) -> tuple[float, float, float, float]:
    def at(a: Any) -> float:
        return float(np.broadcast_to(a, rho_m.lo.shape)[i])

    return (at(rho_m.lo), at(rho_m.hi), at(phi_m.lo), at(phi_m.hi))


def _halves(lo: np.ndarray, hi: np.ndarray, scale: np.ndarray) -> list:
    j = int(np.argmax((hi - lo) / scale))
    mid = 0.5 * (lo[j] + hi[j])
    left_hi, right_lo = hi.copy(), lo.copy()
    left_hi[j], right_lo[j] = mid, mid
    return [(lo.copy(), left_hi), (right_lo, hi.copy())]


def _coords(values: Sequence[float] | np.ndarray) -> str:
    return "(" + ", ".join(f"{float(v):.9g}" for v in values) + ")"


def _box_text(lo: Sequence[float], hi: Sequence[float]) -> str:
    return " x ".join(f"[{a:.9g}, {b:.9g}]" for a, b in zip(lo, hi, strict=True))


def certify_sampled(scenario: Scenario, options: MethodOptions) -> Certificate:
    """The sampled-data certificate of ``scenario`` (its time model not all zero)."""
    kind = scenario.law.kind
    extra: dict[str, Any] = {}
    if kind is LawKind.FIXED:
        reason = (
            "fixed law: its field centre lies on dK (no continuous-time certificate either); "
            "the sampled-data argument covers los and los-measured only"
        )
        return _certificate(scenario, Verdict.UNKNOWN, math.inf, (), None, reason, extra)
    sp_ = spread(scenario)
    extra["sampled_data"] = sp_.to_json()
    if not (math.isfinite(sp_.d_rho) and math.isfinite(sp_.d_phi)):
        reason = (
            "no finite speed bound over K (the 1/rho terms of the bearing rate at rho = 0: "
            "keep the collision face)"
        )
        return _certificate(scenario, Verdict.UNKNOWN, math.inf, (), None, reason, extra)
    faces = []
    for model in scenario_face_models(scenario):
        faces.append(_FaceSearch(model, scenario, sp_, options.max_boxes).run())
        if options.progress is not None:
            options.progress(f"sampled {model.face.name}", faces[-1].boxes)
    margin = max(f.margin for f in faces)
    hint = _hopeless_hint(scenario)
    refuted = [f for f in faces if f.verdict is Verdict.REFUTED]
    if refuted:
        cex = refuted[0].counterexample
        reason = f"{hint}face {refuted[0].name}: {refuted[0].note}"
        return _certificate(scenario, Verdict.REFUTED, margin, tuple(faces), cex, reason, extra)
    if all(f.verdict is Verdict.CERTIFIED for f in faces):
        reason = (
            f"every box of every face has upper bound < 0 (largest {margin:.6g}) for every "
            "held command of the reach-back set"
        )
        return _certificate(scenario, Verdict.CERTIFIED, margin, tuple(faces), None, reason, extra)
    first = next(f for f in faces if f.verdict is not Verdict.CERTIFIED)
    reason = f"{hint}face {first.name}: {first.note}"
    return _certificate(scenario, Verdict.UNKNOWN, math.inf, tuple(faces), None, reason, extra)


def _hopeless_hint(scenario: Scenario) -> str:
    if scenario.time.bearing_noise >= scenario.sensor.alpha:
        return (
            "the bearing noise bound is >= alpha: a measured bearing can lie outside the field "
            "of view (or on the wrong side); "
        )
    return ""


def _certificate(
    scenario: Scenario,
    verdict: Verdict,
    margin: float,
    faces: tuple[FaceResult, ...],
    cex: Counterexample | None,
    reason: str,
    extra: dict[str, Any],
) -> Certificate:
    return Certificate(
        verdict=verdict,
        margin=float(margin),
        method="interval",
        arithmetic=ARITHMETIC,
        faces=faces,
        scenario=scenario,
        counterexample=cex,
        reason=reason,
        extra=dict(extra),
    )


def run_sampled(scenario: Scenario, options: MethodOptions, method: str) -> Certificate:
    """``certify`` for a non-zero time model: "interval", "auto" (falsifier first), "sampling".

    The continuous-time falsifier refutes the sampled loop too when TAU = 0: the sample may
    fall on the instant the state is at its point, with zero error (admissible), and the held
    command is then the CT command there, so hdot > 0 at once. With TAU > 0 it proves nothing.
    "sos" does not cover the time model: ParameterError naming the first non-zero field.
    """
    from viscert.models.errors import ParameterError
    from viscert.models.parameters import FIELDS, TIME_FIELDS, user_value

    t = scenario.time
    if method == "sos":
        name = next(n for n in TIME_FIELDS if getattr(t, n) != 0.0)
        value = user_value(name, getattr(t, name))
        expected = "0 with --method sos (sampled control: interval, auto)"
        raise ParameterError(FIELDS[name].key, value, expected)
    if method in ("auto", "sampling") and t.latency == 0.0:
        from viscert.invariance.certify import run_sampling

        sampled = run_sampling(scenario, options)
        if sampled.verdict is Verdict.REFUTED:
            reason = (
                "with TAU = 0 a sample can fall on the point with zero measurement error, and "
                f"the held command is then the continuous-time one: {sampled.reason}"
            )
            return _certificate_like(sampled, reason)
        if method == "sampling":
            return _certificate_like(sampled, sampled.reason)
    if method == "sampling":
        reason = "sampling refutes a sampled loop only with zero latency; no proof attempted"
        return _certificate(scenario, Verdict.UNKNOWN, math.inf, (), None, reason, {})
    return certify_sampled(scenario, options)


def _certificate_like(cert: Certificate, reason: str) -> Certificate:
    from dataclasses import replace

    return replace(cert, reason=reason)
