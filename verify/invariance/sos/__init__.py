"""Sum-of-squares certificates (issue 5): polynomialise, solve one SDP, round, check exactly.

Public surface:

- :func:`certify_sos` -- a :class:`viscert.invariance.certificate.Certificate` (method "sos");
CERTIFIED
  only after the exact rational check of every condition, otherwise UNKNOWN (never REFUTED:
  a failed SOS search proves nothing).
- :func:`least_k1_sos` -- the least k1 at a given k2 (one SDP), rounded up and checked exactly.
- :func:`largest_margin_sos` -- gains in a box with the largest certified margin (one SDP).
- :func:`sos_search` -- the run behind them (SDP result, exact certificates, checks), for
  certificate files (:mod:`viscert.invariance.sos.certificate_file`) and the notebook.

Covers the line-of-sight laws, with and without feed-forward (every face, corner and the
collision face; see :mod:`viscert.invariance.sos.polynomial`), on the paper's triangle or a
convex footprint (:mod:`viscert.invariance.sos.faces`; slanted and distance edges in their
own frame, :mod:`viscert.invariance.sos.edge_frame`); the fixed law raises
ParameterError("law", ...). The implementation lives here (the package's driver) because
the module list of issue 5 has no separate driver module.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from fractions import Fraction

from viscert.invariance.certificate import Certificate, FaceResult, Verdict
from viscert.invariance.sos.backends import SosBackend, solve_sdp
from viscert.invariance.sos.exact import (
    ARITHMETIC,
    NUMERICAL,
    ExactCertificate,
)
from viscert.invariance.sos.polynomial import round_up
from viscert.invariance.sos.putinar import (
    DELTA_MIN,
    K1_CAP,
    Condition,
    SDPResult,
    SDPStatus,
    SosMode,
)
from viscert.invariance.sos.reuse import fresh_conditions, round_and_check, search_conditions
from viscert.models.parameters import Scenario

__all__ = [
    "SosRun",
    "certify_sos",
    "largest_margin_sos",
    "least_k1_sos",
    "sos_conditions",
    "sos_search",
]

#: Bits of the dyadic rounding of a gain found by the SDP (rounded up for k1).
GAIN_BITS = 30
DEFAULT_DEGREE = 4


@dataclass(frozen=True)
class SosRun:
    """One SOS search: its SDP, the rounded certificates and the outcome of each exact check."""

    sdp: SDPResult
    certificates: tuple[ExactCertificate, ...]
    checks: tuple[tuple[bool, str], ...]
    k1: Fraction | None
    k2: Fraction | None
    degree: int
    seconds_polynomial: float
    seconds_check: float

    @property
    def verified(self) -> bool:
        return bool(self.certificates) and all(ok for ok, _ in self.checks)


def sos_conditions(scenario: Scenario, *, degree: int = DEFAULT_DEGREE) -> list[Condition]:
    """Every (face, leader vertex) condition of the scenario at SOS degree ``degree``."""
    return fresh_conditions(scenario, degree=degree)


def sos_search(
    scenario: Scenario,
    *,
    degree: int = DEFAULT_DEGREE,
    mode: SosMode | str = SosMode.MARGIN,
    k2: float | None = None,
    k_max: tuple[float, float] = (K1_CAP, K1_CAP),
    backend: SosBackend | str = SosBackend.CLARABEL,
) -> SosRun:
    """Solve one SDP (``mode`` as in :func:`viscert.invariance.sos.putinar.solve`), round, check
    exactly.

    "margin" uses the scenario's gains; "least_k1" the given ``k2``; "best" searches both.
    ``backend`` ("clarabel", the default, or "cvxpy") only changes how the SDP is built; the
    rounding and the exact check are the same for both.
    """
    start = time.perf_counter()
    conds = search_conditions(scenario, degree=degree)  # cached across gains (reuse.py)
    poly_s = time.perf_counter() - start
    if mode == SosMode.MARGIN:
        gains = (scenario.gains.k1, scenario.gains.k2)
    elif mode == SosMode.LEAST_K1:
        if k2 is None or not (math.isfinite(k2) and k2 > 0):
            from viscert.models.errors import ParameterError

            raise ParameterError("k2", k2, "a finite number > 0")
        gains = (None, float(k2))
    elif mode == SosMode.BEST:
        gains = (None, None)
    else:
        from viscert.models.errors import ParameterError

        raise ParameterError("mode", mode, "margin, least_k1 or best")
    sdp = solve_sdp(conds, k1=gains[0], k2=gains[1], mode=mode, k_max=k_max, backend=backend)
    if sdp.status is not SDPStatus.OPTIMAL or sdp.k1 is None or sdp.k2 is None:
        return SosRun(sdp, (), (), None, None, degree, poly_s, 0.0)
    # Fixed gains are exact rationals of their floats; found gains are rounded (k1 up).
    k1 = Fraction(sdp.k1) if gains[0] is not None else round_up(Fraction(sdp.k1), GAIN_BITS)
    k2q = (
        Fraction(sdp.k2)
        if gains[1] is not None
        else Fraction(round(sdp.k2 * 2**GAIN_BITS), 2**GAIN_BITS)
    )
    start = time.perf_counter()
    least = Fraction(DELTA_MIN)
    deltas = [
        least
        if mode == SosMode.LEAST_K1
        else Fraction(math.floor(sol.delta * 2**GAIN_BITS), 2**GAIN_BITS)
        for sol in sdp.solutions
    ]
    certs, checks = round_and_check(conds, sdp.solutions, deltas, k1=k1, k2=k2q)
    return SosRun(sdp, certs, checks, k1, k2q, degree, poly_s, time.perf_counter() - start)


def certify_sos(scenario: Scenario, *, degree: int = DEFAULT_DEGREE) -> Certificate:
    """Certify the scenario's gains with SOS; CERTIFIED only after the exact check.

    Parameters
    ----------
    scenario : a ``los`` or ``los-measured`` scenario (the fixed law: ParameterError "law").
    degree : the degree of sigma_0 (even, >= 4); also the order of the phi enclosure.
    """
    return certificate_of_run(scenario, sos_search(scenario, degree=degree, mode=SosMode.MARGIN))


def certificate_of_run(scenario: Scenario, run: SosRun) -> Certificate:
    """The Certificate of a finished SOS search (deterministic: no timings inside)."""
    degree = run.degree
    extra = {
        "sos": {
            "degree": degree,
            "sdp_status": run.sdp.status.value,
            "gram_sizes": list(run.sdp.sizes),
        }
    }
    if not run.certificates:
        return Certificate(
            Verdict.UNKNOWN,
            math.inf,
            "sos",
            NUMERICAL,
            (),
            scenario,
            reason=f"SDP status {run.sdp.status.value}: no certificate",
            extra=extra,
        )
    faces = []
    for name in dict.fromkeys(c.condition.face for c in run.certificates):
        mine = [
            (c, ok)
            for c, (ok, _) in zip(run.certificates, run.checks, strict=True)
            if c.condition.face == name
        ]
        proved = all(ok and c.delta > 0 for c, ok in mine)
        margin = -float(min(c.delta for c, _ in mine))
        notes = [
            msg
            for c, (ok, msg) in zip(run.certificates, run.checks, strict=True)
            if c.condition.face == name and not ok
        ]
        faces.append(
            FaceResult(
                name=name,
                constraint=mine[0][0].condition.constraint,
                verdict=Verdict.CERTIFIED if proved else Verdict.UNKNOWN,
                margin=margin if proved else math.inf,
                boxes=len(mine),
                note="; ".join(notes) or f"{len(mine)} vertex conditions checked exactly",
            )
        )
    ok = all(f.verdict is Verdict.CERTIFIED for f in faces)
    margin = max(f.margin for f in faces)
    reason = (
        "every face and leader vertex has an exactly checked Putinar certificate"
        if ok
        else "some condition has no exactly checked certificate with delta > 0"
    )
    return Certificate(
        Verdict.CERTIFIED if ok else Verdict.UNKNOWN,
        margin if ok else math.inf,
        "sos",
        ARITHMETIC if ok else NUMERICAL,
        tuple(faces),
        scenario,
        reason=reason,
        extra=extra,
    )


def least_k1_sos(scenario: Scenario, k2: float, *, degree: int = DEFAULT_DEGREE) -> float | None:
    """The least k1 at ``k2`` whose SOS certificate passed the exact check (None: none found)."""
    run = sos_search(scenario, degree=degree, mode=SosMode.LEAST_K1, k2=k2)
    if not run.verified or run.k1 is None:
        return None
    if Fraction(float(run.k1)) != run.k1:
        return None  # a dyadic of GAIN_BITS bits is an exact float; anything else is not claimed
    return float(run.k1)


def largest_margin_sos(
    scenario: Scenario, *, k1_max: float, k2_max: float, degree: int = DEFAULT_DEGREE
) -> tuple[float, float, float] | None:
    """(k1, k2, margin) in [0, k1_max] x [0, k2_max] with the largest exactly checked margin.

    The returned gains are the exact rationals that were checked (k1 rounded up from the SDP
    point, k2 rounded to nearest), converted to float; None when no check passed.
    """
    run = sos_search(scenario, degree=degree, mode=SosMode.BEST, k_max=(k1_max, k2_max))
    if not run.verified or run.k1 is None or run.k2 is None:
        return None
    if Fraction(float(run.k1)) != run.k1 or Fraction(float(run.k2)) != run.k2:
        return None  # dyadics of GAIN_BITS bits are exact floats; anything else is not claimed
    return float(run.k1), float(run.k2), -float(min(c.delta for c in run.certificates))
