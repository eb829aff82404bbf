"""Where the sampled follower is certified in the gain plane: a grid of sampled-data proofs.

The continuous-time safe gain set is convex (hdot is affine in (k1, k2) at each boundary
point), so :func:`viscert.gains.region.gain_region` proves a polygon from its vertices. The
sampled-data certificate (:mod:`viscert.invariance.sampled_data`) is not affine in the gains:
larger gains move the loop faster, so the reach-back set of the held command grows with
them, and its safe set need not be convex -- no polygon follows from certified vertices.
It is contained in the continuous-time safe set (the held command set contains the CT
command), so it shrinks as T_S grows. Here it is *sampled*: every grid point of the box
inside the proved CT polygon gets its own sampled-data certificate; each certified point is a
proof for that gain pair only, never for the space between the points.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from viscert.gains.polygon import contains
from viscert.gains.region import GainRegion, gain_region
from viscert.invariance.certificate import Verdict
from viscert.models.parameters import Gains, Scenario, TimeModel

#: Grid points per gain axis over the box (the region figure's dots).
SAMPLED_GRID = 10


@dataclass(frozen=True)
class SampledRegion:
    """The CT region and, per grid point inside it, the sampled-data verdict."""

    continuous: GainRegion
    time: TimeModel
    #: (k1, k2, verdict, margin) per grid point inside the CT polygon.
    points: tuple[tuple[float, float, Verdict, float], ...]
    grid: int
    seconds: float

    @property
    def certified(self) -> tuple[tuple[float, float], ...]:
        return tuple((a, b) for a, b, v, _ in self.points if v is Verdict.CERTIFIED)


def grid_points(region: GainRegion, grid: int) -> list[tuple[float, float]]:
    """The points of a grid x grid lattice of the box (first row and column at box / grid)
    that lie inside the certified CT polygon."""
    polygon = np.asarray(region.vertices, dtype=np.float64)
    k1s = np.linspace(region.box[0] / grid, region.box[0], grid)
    k2s = np.linspace(region.box[1] / grid, region.box[1], grid)
    if len(polygon) < 3:
        return []
    return [(float(a), float(b)) for b in k2s for a in k1s if contains(polygon, np.array([a, b]))]


def sampled_region(
    scenario: Scenario,
    *,
    k1_max: float,
    k2_max: float,
    grid: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> SampledRegion:
    """The CT region of ``scenario`` (time model dropped) and sampled proofs on its grid
    (``grid`` points per axis, default SAMPLED_GRID)."""
    from viscert.invariance.certify import certify

    grid = SAMPLED_GRID if grid is None else grid
    start = time.perf_counter()
    say = progress or (lambda _msg: None)
    ct = dataclasses.replace(scenario, time=TimeModel())
    region = gain_region(ct, k1_max=k1_max, k2_max=k2_max, progress=say)
    points = []
    for k1, k2 in grid_points(region, grid):
        say(f"sampled certificate at k1 = {k1:.4g}, k2 = {k2:.4g}")
        cert = certify(dataclasses.replace(scenario, gains=Gains(k1, k2)), method="interval")
        points.append((k1, k2, cert.verdict, float(cert.margin)))
    elapsed = time.perf_counter() - start
    return SampledRegion(region, scenario.time, tuple(points), grid, elapsed)
