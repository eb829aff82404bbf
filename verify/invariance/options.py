"""What a certification run may use: the options every registered method receives.

A module of its own so that :mod:`viscert.invariance.methods` (the registry) and
:mod:`viscert.invariance.certify` (the engines) share one value type without importing each
other at module level.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: Called with (stage, count) as faces are done.
Progress = Callable[[str, int], None]


#: Largest ``grid`` (sampling points per face coordinate: grid^2 points per face in memory).
MAX_GRID = 4096
#: Largest ``max_boxes`` (interval boxes per face): a budget, not a memory bound.
MAX_MAX_BOXES = 10_000_000


@dataclass(frozen=True, kw_only=True)
class MethodOptions:
    """What a run may use; each method reads the fields it needs and ignores the rest."""

    #: Sampling points per free coordinate of a face (>= 2).
    grid: int
    #: Box budget per face of the interval method (>= 1).
    max_boxes: int
    #: Extra seeded random samples per face, and their seed.
    random_points: int = 0
    seed: int = 0
    #: Called with (stage, count) as faces are done; never prints by itself.
    progress: Progress | None = None
