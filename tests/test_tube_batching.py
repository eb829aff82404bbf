"""The batched and reused tube steps give the floats of the loops they replace (issue 13).

Each vectorised function is compared, bit for bit, with the plain loop it replaced, written out
here: a speed-up of a proof step must not change the proof.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from numpy.typing import NDArray
from viscert.arithmetic import face_lifting
from viscert.arithmetic.face_lifting import SLAB_SPLITS, FilippovIntervals
from viscert.arithmetic.interval import Interval
from viscert.arithmetic.interval_codegen import run
from viscert.mission import clearance, follower_tube, leader_tube
from viscert.mission.follower_tube import (
    REACH_STEP,
    SCHEDULE_WINDOW,
    LeaderSchedule,
    reach,
    reach_run,
)
from viscert.mission.turns import start_box
from viscert.models.leader_plan import leader_plan
from viscert.models.map_format import default_map
from viscert.models.numeric import scenario_vector
from viscert.models.parameters import Gains

FloatArray = NDArray[np.float64]


def _slabs_by_loop(
    tube_lo: FloatArray, tube_hi: FloatArray, faces: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The face slabs box by box (the loop ``face_lifting._slabs`` had before it was indexed)."""
    n = tube_lo.size
    inner = [k / SLAB_SPLITS for k in range(1, SLAB_SPLITS)]
    cuts = [
        [tube_lo[j], *(tube_lo[j] + f * (tube_hi[j] - tube_lo[j]) for f in inner), tube_hi[j]]
        for j in range(n)
    ]
    box_lo, box_hi = [], []
    for f in range(2 * n):
        i = f // 2
        others = [j for j in range(n) if j != i]
        for pieces in itertools.product(range(SLAB_SPLITS), repeat=n - 1):
            blo, bhi = np.empty(n), np.empty(n)
            for j, k in zip(others, pieces, strict=True):
                blo[j], bhi[j] = cuts[j][k], cuts[j][k + 1]
            blo[i], bhi[i] = faces[f]
            box_lo.append(blo)
            box_hi.append(bhi)
    return np.array(box_lo), np.array(box_hi)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_slabs_are_the_loops_boxes(n: int) -> None:
    rng = np.random.default_rng(13 + n)
    for _ in range(50):
        lo = rng.normal(size=n) * 10.0 ** rng.integers(-8, 3)
        hi = lo + np.abs(rng.normal(size=n)) * rng.choice([0.0, 1e-9, 1.0], size=n)
        faces = np.sort(rng.normal(size=(2 * n, 2)), axis=1)
        got = face_lifting._slabs(lo, hi, faces)
        want = _slabs_by_loop(lo, hi, faces)
        for g, w in zip(got, want, strict=True):
            assert g.shape == w.shape
            np.testing.assert_array_equal(g, w)


def _w_over_by_loop(box: tuple[FloatArray, FloatArray], u: float, k: float) -> tuple[float, float]:
    """w_L over one box of (rho_L, psi_L, e) as ``leader_tube._w_over`` computed it before the
    steps were batched (np.linspace per coordinate, one program run per box)."""
    lo, hi = box
    splits = leader_tube.W_SPLITS
    cuts = [np.linspace(lo[j], hi[j], splits + 1) for j in range(3)]
    cuts = [np.concatenate(([lo[j]], c[1:-1], [hi[j]])) for j, c in enumerate(cuts)]
    grid = np.array(np.meshgrid(*[range(splits)] * 3, indexing="ij")).reshape(3, -1)
    args = [Interval(cuts[j][grid[j]], cuts[j][grid[j] + 1]) for j in range(3)]
    n = grid.shape[1]
    args += [Interval(np.full(n, u), np.full(n, u)), Interval(np.full(n, k), np.full(n, k))]
    (w,), _ = run(leader_tube._programs()["w"], FilippovIntervals, args)
    if np.isnan(w.lo).any() or np.isnan(w.hi).any():
        return -math.inf, math.inf
    return float(w.lo.min()), float(w.hi.max())


def test_batched_w_is_the_per_box_w() -> None:
    """Random boxes of the field phase (some of zero width in some coordinates, some through
    rho_L = 0) in one batch, each against its own run."""
    plan = leader_plan(default_map(), {0: 3.42})
    rng = np.random.default_rng(17)
    centre = np.column_stack(
        [rng.uniform(-0.5, 8.0, 60), rng.uniform(-3.0, 3.0, 60), rng.uniform(-2.0, 2.0, 60)]
    )
    width = np.abs(rng.normal(size=(60, 3))) * rng.choice([0.0, 1e-6, 0.3], size=(60, 3))
    lo, hi = centre - width, centre + width
    got = leader_tube._w_over_many(lo, hi, plan.u_L, plan.k_L)
    want = np.array(
        [_w_over_by_loop((lo[i], hi[i]), plan.u_L, plan.k_L) for i in range(lo.shape[0])]
    )
    np.testing.assert_array_equal(got, want)
    assert (lo[:, 0] < 0.0).any() and (width == 0.0).any()  # both kinds of box were tried


def _schedule(w: FloatArray) -> LeaderSchedule:
    """Windows of SCHEDULE_WINDOW with u_L = 1 and the w_L ranges [w - 0.01, w + 0.01]."""
    edges = SCHEDULE_WINDOW * np.arange(w.size + 1, dtype=np.float64)
    u = np.tile([1.0, 1.0], (w.size, 1))
    return LeaderSchedule(edges, u, np.column_stack([w - 0.01, w + 0.01]))


def test_tube_reusing_an_earlier_one_is_the_same_tube() -> None:
    """Two leader schedules equal for the first 2 s: the second tube, given the first as
    ``previous``, takes its first 2 s from it and is bit for bit the tube computed afresh."""
    cellmap = default_map()
    scenario = dataclasses.replace(cellmap.scenario, gains=Gains(1.0, 1.14592))
    params, start = scenario_vector(scenario), start_box(cellmap)
    kind = scenario.law.kind
    rng = np.random.default_rng(5)
    w_a = rng.uniform(-0.2, 0.2, 20)
    w_b = np.concatenate([w_a[:10], rng.uniform(-0.2, 0.2, 10)])
    first = reach(kind, params, start, _schedule(w_a), 3.9)
    run = reach_run(kind, params, start, _schedule(w_a), first)
    shared = follower_tube._reusable(
        run, kind, tuple(params), start, _schedule(w_b), 3.9, REACH_STEP
    )
    assert shared is not None
    assert shared.t[-1] == pytest.approx(10 * SCHEDULE_WINDOW, abs=REACH_STEP)  # windows 0-9
    fresh = reach(kind, params, start, _schedule(w_b), 3.9)
    again = reach(kind, params, start, _schedule(w_b), 3.9, previous=run)
    assert fresh.failure is None and again.failure is None and fresh.t[-1] == 3.9
    for got, want in ((again.t, fresh.t), (again.lo, fresh.lo), (again.hi, fresh.hi)):
        np.testing.assert_array_equal(got, want)
    assert not np.array_equal(fresh.hi, first.hi)  # the schedules did differ after 2 s
    other = dataclasses.replace(run, params=(*run.params[:-1], run.params[-1] + 1.0))
    assert (
        follower_tube._reusable(other, kind, tuple(params), start, _schedule(w_b), 3.9, REACH_STEP)
        is None
    )


def _same_tubes(a: leader_tube.LeaderTube, b: leader_tube.LeaderTube) -> bool:
    """Every span, field by field (arrays bit for bit), the exits and the failure."""
    if (a.exits, a.failure, a.complete_cells, len(a.spans)) != (
        b.exits,
        b.failure,
        b.complete_cells,
        len(b.spans),
    ):
        return False
    for x, y in zip(a.spans, b.spans, strict=True):
        for f in dataclasses.fields(x):
            u, v = getattr(x, f.name), getattr(y, f.name)
            same = np.array_equal(u, v) if isinstance(u, np.ndarray) else u == v
            if not same:
                return False
    return True


def test_leader_tube_reusing_a_field_is_the_same_tube(monkeypatch: pytest.MonkeyPatch) -> None:
    """Tubes of the built-in plan for two radii share the first field phase: the second,
    computed after the first, is the tube computed with nothing remembered."""
    cellmap = default_map()
    monkeypatch.setattr(leader_tube, "_FIELDS", {})
    fresh = leader_tube.leader_tube(cellmap, {0: 3.0})
    monkeypatch.setattr(leader_tube, "_FIELDS", {})  # forget it
    first = leader_tube.leader_tube(cellmap, {0: 3.42})
    assert len(leader_tube._FIELDS) == 2
    again = leader_tube.leader_tube(cellmap, {0: 3.0})
    assert fresh.failure is None and _same_tubes(again, fresh)
    assert not _same_tubes(first, fresh)
    assert again.spans[0] is first.spans[0]  # taken from the first tube, not computed again
    assert len(leader_tube._FIELDS) == 3  # leg 1 for the second radius was enclosed anew


def test_sight_clearance_in_chunks_is_all_pairs_at_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """The sight bound of 300 random box pairs (a few metres apart, as leader and follower)
    in chunks equals the one-array computation."""
    cellmap = default_map()
    rng = np.random.default_rng(3)
    leader = rng.uniform(-1.0, 25.0, size=(300, 2))
    centres = np.stack([leader, leader + rng.uniform(-3.0, 3.0, size=(300, 2))])
    half = np.abs(rng.normal(scale=0.05, size=(2, 300, 2)))
    boxes = (centres[0] - half[0], centres[0] + half[0], centres[1] - half[1], centres[1] + half[1])
    chunked = clearance._sight_clearance(cellmap, *boxes)
    monkeypatch.setattr(clearance, "SIGHT_CHUNK", 10**9)
    np.testing.assert_array_equal(chunked, clearance._sight_clearance(cellmap, *boxes))
