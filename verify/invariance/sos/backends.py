"""Who builds and solves the SOS programme: one entry point, one table of back ends.

Both back ends state the same programme (:func:`viscert.invariance.sos.putinar.solve`'s
variables, constraints, Gram floor, caps and regulariser) and both hand it to Clarabel:

- ``clarabel`` (the default): the conic data written directly for Clarabel's own API
  (:mod:`viscert.invariance.sos.direct`), ~10x faster than
- ``cvxpy``: cvxpy's modelling layer (:func:`viscert.invariance.sos.putinar.solve`), the
  original path, kept as the benchmark's baseline and as a fallback.

Neither answer is a proof: the rounding and exact check of :mod:`viscert.invariance.sos.exact`
decide, the same for both.
"""

from __future__ import annotations

import enum

from viscert.invariance.sos.direct import solve_clarabel
from viscert.invariance.sos.putinar import K1_CAP, Condition, SDPResult, solve


class SosBackend(enum.StrEnum):
    """The ``backend`` of :func:`solve_sdp` and of ``sos_search``."""

    CLARABEL = "clarabel"
    CVXPY = "cvxpy"


def solve_sdp(
    conditions: list[Condition],
    *,
    k1: float | None,
    k2: float | None,
    mode: str,
    k_max: tuple[float, float] = (K1_CAP, K1_CAP),
    backend: SosBackend | str = SosBackend.CLARABEL,
) -> SDPResult:
    """One SDP for all conditions (``mode`` as in :func:`viscert.invariance.sos.putinar.solve`),
    built by ``backend``."""
    if backend == SosBackend.CLARABEL:
        return solve_clarabel(conditions, k1=k1, k2=k2, mode=mode, k_max=k_max)
    if backend == SosBackend.CVXPY:
        return solve(conditions, k1=k1, k2=k2, mode=mode, k_max=k_max)
    raise ValueError(f"backend: got {backend!r}, expected clarabel or cvxpy")
