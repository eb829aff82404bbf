"""The dense sampling falsifier: the robust margin on a grid of every face of dK.

The robust margin max_{v_L in box} hdot (exact, :func:`viscert.invariance.robust.robust_margin`) is
evaluated on a tensor grid of each face (endpoints, hence corners, included), optionally on
seeded random points, then pushed up by a few rounds of shrinking local grids around the worst
sample. For the fixed law, extra probes surround the field centre, where varphidot is
unbounded. It only falsifies, never proves: a sampled maximum < 0 says nothing about the
points between samples.

Speed comes from broadcasting: a 2-D face is evaluated as a column of its first coordinate
against a row of its second, so every sub-expression of one coordinate alone is computed once
per grid line, not once per point.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from viscert.invariance.certificate import Counterexample
from viscert.invariance.robust import robust_margin, worst_input
from viscert.models.numeric_forms import (
    FaceModel,
    FloatArray,
    polar_to_cartesian,
    scenario_face_models,
    scenario_vector,
)
from viscert.models.parameters import LawKind, Scenario

if TYPE_CHECKING:  # mpmath.mpf is a context attribute, a subclass of _mpf made at import
    from mpmath.ctx_mp_python import _mpf

#: Grid points per free coordinate of a 2-D face (1-D faces, the corners, get more).
DEFAULT_GRID = 512
#: A corner (one free coordinate) is sampled with this many times ``grid`` points.
CORNER_GRID_FACTOR = 16
#: Points evaluated per numpy call; bounds memory (a few arrays of this many float64).
BLOCK_POINTS = 1 << 18
#: Local refinement: rounds, points per axis per round, and the shrink factor per round.
REFINE_ROUNDS = 6
REFINE_POINTS = 17
REFINE_SHRINK = 6.0
#: Field-centre probes (fixed law): distances relative to r_d, and directions per distance.
CENTRE_RADII = tuple(10.0**-k for k in range(2, 9))
CENTRE_DIRECTIONS = 72
#: Decimal digits of the re-check of a counterexample's margin.
CHECK_DIGITS = 50


@dataclass(frozen=True)
class FaceSample:
    """The worst sampled point of one face: its free coordinates and its robust margin."""

    face: str
    constraint: str
    free: tuple[float, ...]
    margin: float
    points: int
    seconds: float = 0.0


def margin_at(model: FaceModel, scenario: Scenario, *coords: FloatArray) -> FloatArray:
    """The robust margin at broadcastable free coordinates; -inf where it is not finite.

    Non-finite values arise at singular points (rho = 0, the fixed law's field centre);
    they are not counterexamples, so they never win the maximum.
    """
    with np.errstate(all="ignore"):
        parts = model.parts(*coords, *scenario_vector(scenario))
        margin = robust_margin(parts, scenario.gains.k1, scenario.gains.k2, scenario.leader)
    return np.where(np.isfinite(margin), margin, -np.inf)


def grid_maximum(
    model: FaceModel, scenario: Scenario, axes: Sequence[FloatArray]
) -> tuple[tuple[float, ...], float, int]:
    """Maximum of the margin over the tensor grid of ``axes`` (blocked broadcasting)."""
    best_value, best_point = -math.inf, tuple(float(a[0]) for a in axes)
    if len(axes) == 1:
        (a,) = axes
        for start in range(0, a.size, BLOCK_POINTS):
            m = margin_at(model, scenario, a[start : start + BLOCK_POINTS])
            i = int(np.argmax(m))
            if m[i] > best_value:
                best_value, best_point = float(m[i]), (float(a[start + i]),)
        return best_point, best_value, a.size
    a, b = axes
    rows = max(1, BLOCK_POINTS // b.size)
    for start in range(0, a.size, rows):
        block = a[start : start + rows]
        m = margin_at(model, scenario, block[:, None], b[None, :])
        i, j = np.unravel_index(int(np.argmax(m)), m.shape)
        if m[i, j] > best_value:
            best_value, best_point = float(m[i, j]), (float(block[i]), float(b[j]))
    return best_point, best_value, a.size * b.size


def scattered_maximum(
    model: FaceModel, scenario: Scenario, points: FloatArray
) -> tuple[tuple[float, ...], float, int]:
    """Maximum of the margin over scattered points (rows of ``points``)."""
    best_value, best_point = -math.inf, tuple(float(v) for v in points[0])
    for start in range(0, points.shape[0], BLOCK_POINTS):
        chunk = points[start : start + BLOCK_POINTS]
        m = margin_at(model, scenario, *chunk.T)
        i = int(np.argmax(m))
        if m[i] > best_value:
            best_value, best_point = float(m[i]), tuple(float(v) for v in chunk[i])
    return best_point, best_value, points.shape[0]


def refine(
    model: FaceModel,
    scenario: Scenario,
    free: tuple[float, ...],
    margin: float,
    half_widths: Sequence[float],
    bounds: Sequence[tuple[float, float]],
    *,
    rounds: int = REFINE_ROUNDS,
) -> tuple[tuple[float, ...], float, int]:
    """Shrinking local grids around ``free``; returns a point whose margin is >= ``margin``.

    ``bounds`` are the face's (lo, hi) per free coordinate (:meth:`FaceModel.bounds`).
    """
    widths = list(half_widths)
    count = 0
    for _ in range(rounds):
        axes = [
            np.unique(np.clip(np.linspace(c - w, c + w, REFINE_POINTS), lo, hi))
            for c, w, (lo, hi) in zip(free, widths, bounds, strict=True)
        ]
        point, value, n = grid_maximum(model, scenario, axes)
        count += n
        if value > margin:
            free, margin = point, value
        widths = [w / REFINE_SHRINK for w in widths]
    return free, margin, count


def centre_probes(
    model: FaceModel, scenario: Scenario, bounds: Sequence[tuple[float, float]]
) -> FloatArray | None:
    """Face points at small distances from the fixed law's field centre, in many directions.

    The centre r_d_vec = -r_d (cos gamma, sin gamma) lies on both side faces (rho = r_d,
    any bearing); F(r1) vanishes there and varphidot grows like 1/|r1|. Returns the probes
    as rows of free coordinates, or None when the face is not parametrised by (rho, theta).
    """
    if model.free_names != ("rho", "theta") or scenario.law.kind is not LawKind.FIXED:
        return None
    r_d, g = scenario.formation.r_d, scenario.law.gamma
    radii = r_d * np.asarray(CENTRE_RADII)[:, None]
    angles = np.linspace(-np.pi, np.pi, CENTRE_DIRECTIONS, endpoint=False)[None, :]
    x = (-r_d * math.cos(g) + radii * np.cos(angles)).ravel()
    y = (-r_d * math.sin(g) + radii * np.sin(angles)).ravel()
    (rho_lo, rho_hi), _ = bounds
    rho, theta = np.hypot(x, y), np.arctan2(y, x)
    inside = (rho >= rho_lo) & (rho <= rho_hi)
    return np.column_stack([rho[inside], theta[inside]])


def face_axes(bounds: Sequence[tuple[float, float]], grid: int) -> list[FloatArray]:
    """The grid of every free coordinate, endpoints included."""
    n = grid if len(bounds) > 1 else grid * CORNER_GRID_FACTOR
    return [np.linspace(lo, hi, n) for lo, hi in bounds]


def sample_face(
    model: FaceModel,
    scenario: Scenario,
    *,
    grid: int = DEFAULT_GRID,
    random_points: int = 0,
    seed: int = 0,
) -> FaceSample:
    """The worst point of one face: grid, random points, field-centre probes, refinement."""
    start = time.perf_counter()
    bounds = model.bounds(scenario)
    axes = face_axes(bounds, grid)
    free, margin, count = grid_maximum(model, scenario, axes)
    candidates = []
    if random_points > 0:
        rng = np.random.default_rng(seed)
        lo, hi = np.array(bounds).T
        candidates.append(rng.uniform(lo, hi, size=(random_points, lo.size)))
    probes = centre_probes(model, scenario, bounds)
    if probes is not None and probes.size:
        candidates.append(probes)
    for points in candidates:
        point, value, n = scattered_maximum(model, scenario, points)
        count += n
        if value > margin:
            free, margin = point, value
    if math.isfinite(margin):
        steps = [2.0 * (a[-1] - a[0]) / max(a.size - 1, 1) for a in axes]
        free, margin, n = refine(model, scenario, free, margin, steps, bounds)
        count += n
    return FaceSample(
        face=model.name,
        constraint=model.constraint,
        free=free,
        margin=margin,
        points=count,
        seconds=time.perf_counter() - start,
    )


def falsify(
    scenario: Scenario,
    *,
    grid: int = DEFAULT_GRID,
    random_points: int = 0,
    seed: int = 0,
    progress: Callable[[str, int], None] | None = None,
) -> tuple[FaceSample, ...]:
    """The worst sample of every face of dK (corners and the collision face included)."""
    samples = []
    models = scenario_face_models(scenario)
    for index, model in enumerate(models):
        sample = sample_face(
            model, scenario, grid=grid, random_points=random_points, seed=seed + index
        )
        samples.append(sample)
        if progress is not None:
            progress(f"sampling {model.name}", sample.points)
    return tuple(samples)


def model_for(scenario: Scenario, face: str) -> FaceModel:
    """The face model named ``face`` for the scenario's law."""
    for model in scenario_face_models(scenario):
        if model.name == face:
            return model
    raise ValueError(f"face: got {face!r}, expected a face of dK")


@cache
def _mp_parts(model: FaceModel) -> Callable[..., list[Any]]:
    import sympy as sp
    from viscert.models.codegen import MPMATH_MODULES

    return sp.lambdify(list(model.args), list(model.split.parts()), modules=MPMATH_MODULES)


def checked_margin(scenario: Scenario, face: str, free: Sequence[float]) -> _mpf:
    """The robust margin at a face point in :data:`CHECK_DIGITS`-digit arithmetic.

    The inputs (floats) are taken as exact. Not a rigorous enclosure, so no verdict rests
    on it: a REFUTED verdict needs hdot > 0 proved in arb
    (:func:`viscert.invariance.refutation.prove_point`); this is a cross-check for tests.
    """
    import mpmath

    fn = _mp_parts(model_for(scenario, face))
    with mpmath.workdps(CHECK_DIGITS):
        values = [mpmath.mpf(v) for v in (*free, *scenario_vector(scenario))]
        parts = tuple(fn(*values))
        k1, k2 = mpmath.mpf(scenario.gains.k1), mpmath.mpf(scenario.gains.k2)
        # robust_margin is elementwise (typed for arrays): on mpf parts it returns an mpf
        return cast("_mpf", robust_margin(parts, k1, k2, scenario.leader))


def to_counterexample(scenario: Scenario, sample: FaceSample) -> Counterexample:
    """The counterexample of a sample: q = (x, y, beta), the worst v_L and hdot there."""
    model = model_for(scenario, sample.face)
    free = np.asarray(sample.free, dtype=np.float64)
    state = model.point(free, scenario)
    x, y, beta = polar_to_cartesian(
        np.float64(state["rho"]), np.float64(state["theta"]), state["phi"]
    )
    parts = model.parts(*free, *scenario_vector(scenario))
    u_L, w_L = worst_input(parts, scenario.leader)
    return Counterexample(
        face=sample.face,
        constraint=sample.constraint,
        q=(float(x), float(y), float(beta)),
        v_L=(float(u_L), float(w_L)),
        hdot=sample.margin,
    )
