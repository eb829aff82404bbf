"""Volumes of K and of unions of family members, in the state space (x, y, beta).

Every set here is theta-independent and given in (rho, phi). The map (rho, theta, phi) ->
(x, y, beta) has Jacobian rho (x, y -> rho, theta) times 1 (beta = theta + pi - phi at fixed
theta), so vol = 2 pi * integral of rho drho dphi.

K's volume is a closed form: for rho <= D every |phi| <= alpha is in K, for D < rho <= L_s
only acos(D / rho) <= |phi| <= alpha, and the antiderivative of rho acos(D / rho) is
rho^2 / 2 acos(D / rho) - D / 2 sqrt(rho^2 - D^2).

A union of members is measured from *inner boxes*: |phi| is cut into cells; in a cell
[p0, p1] a member with alpha' >= p1 contains rho in [rho_lo, min(R', D' / cos(p0))] for
every phi of the cell (D / cos(phi) grows with |phi|), so the merged rho intervals are boxes
inside the union and their volume is a lower bound of its volume.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from viscert.models.parameters import Scenario
from viscert.reachability.family import Member

#: |phi| cells of the inner boxes (per sign of phi).
PHI_CELLS = 400
#: Relative shrink of every box's rho_hi, so that float rounding of D / cos(p0) cannot put a
#: box edge outside its member.
BOX_SHRINK = 1e-12


def k_volume(scenario: Scenario) -> float:
    """Volume of K in (x, y, beta) (closed form)."""
    sensor = scenario.sensor
    alpha, D, L = sensor.alpha, sensor.front_distance, sensor.L_s
    lo = 2 * scenario.formation.r_0 if scenario.include_collision else 0.0

    def far(rho: float) -> float:  # antiderivative of rho acos(D / rho)
        return 0.5 * rho**2 * math.acos(min(1.0, D / rho)) - 0.5 * D * math.sqrt(rho**2 - D**2)

    near = alpha * (D**2 - lo**2)  # integral of 2 alpha rho over [lo, D]
    outer = alpha * (L**2 - D**2) - 2.0 * (far(L) - far(D))
    return 2.0 * math.pi * (near + outer)


@dataclass(frozen=True)
class InnerBox:
    """rho in [rho_lo, rho_hi], phi in [phi_lo, phi_hi], theta in [-pi, pi] (polar)."""

    rho_lo: float
    rho_hi: float
    phi_lo: float
    phi_hi: float

    def volume(self) -> float:
        return math.pi * (self.rho_hi**2 - self.rho_lo**2) * (self.phi_hi - self.phi_lo)

    def to_json(self) -> dict[str, list[float]]:
        return {
            "rho": [self.rho_lo, self.rho_hi],
            "phi": [self.phi_lo, self.phi_hi],
            "theta": [-math.pi, math.pi],
        }


def _merge(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], hi))
        else:
            out.append((lo, hi))
    return out


def inner_boxes(
    members: Sequence[Member], alpha: float, *, cells: int = PHI_CELLS
) -> list[InnerBox]:
    """Boxes inside the union of ``members`` (both signs of phi), see the module docstring."""
    boxes: list[InnerBox] = []
    for i in range(cells):
        p0, p1 = alpha * i / cells, alpha * (i + 1) / cells
        spans = [(m.rho_lo, cell_top(m, p0, p1)) for m in members if m.alpha >= p1]
        for lo, hi in _merge([sp for sp in spans if sp[1] > sp[0]]):
            boxes.append(InnerBox(lo, hi, p0, p1))
            boxes.append(InnerBox(lo, hi, -p1, -p0))
    return boxes


def cell_top(member: Member, p0: float, p1: float) -> float:
    """The least outer range of ``member`` over 0 <= p0 <= |phi| <= p1 (D / cos(phi) is
    least at p0, a chamfer segment's E / cos(|phi| - c) at the |phi| nearest c), chamfer
    values shrunk by BOX_SHRINK against the rounding of the cosines."""
    top = min(member.cap, member.front / math.cos(p0))
    for c, E, lo, hi in member.chamfer:
        a, b = max(p0, lo), min(p1, hi)
        if a <= b:
            nearest = min(max(c, a), b)
            top = min(top, E / math.cos(nearest - c) * (1.0 - BOX_SHRINK))
    return top


def in_member(member: Member, rho: float, phi: float, *, tol: float) -> bool:
    """True when (rho, phi) is inside ``member`` by at least ``tol`` in every constraint."""
    return (
        abs(phi) <= member.alpha - tol
        and member.rho_lo + tol <= rho
        and rho <= member.cap - tol
        and rho * math.cos(phi) <= member.front - tol
        and all(
            rho * math.cos(abs(phi) - c) <= E - tol
            for c, E, lo, hi in member.chamfer
            if lo <= abs(phi) <= hi
        )
    )
