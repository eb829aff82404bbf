"""Half-planes in gain space cut out by boundary points (the affine split in (k1, k2)).

At a face point q the worst case over the leader box is c1(q) k1 + c2(q) k2 + b(q), with
b = c0 + u_LM |b_u| (or u_LM max(b_u, 0)) + w_LM |b_w|. Every safe gain pair satisfies
c1 k1 + c2 k2 + b < 0 at every boundary point, so each sampled point gives a *necessary*
condition: the cuts of a finite sample describe a superset of the safe gain set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from viscert.gains.polygon import FloatArray
from viscert.invariance.certificate import Counterexample
from viscert.invariance.robust import robust_margin
from viscert.models.numeric import FaceModel, scenario_face_models, scenario_vector
from viscert.models.parameters import Scenario

#: Free coordinates per face for the dense cut sample (per axis).
DEFAULT_CUT_GRID = 96


@dataclass(frozen=True)
class Cuts:
    """Rows (c1, c2, -b): c1 k1 + c2 k2 <= -b, with the face each row comes from."""

    rows: FloatArray
    faces: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.rows)

    def extend(self, other: Cuts) -> Cuts:
        return Cuts(np.vstack([self.rows, other.rows]), self.faces + other.faces)

    def of_face(self, name: str) -> FloatArray:
        mask = np.array([f == name for f in self.faces], dtype=bool)
        return self.rows[mask]


def grid_points(model: FaceModel, scenario: Scenario, n: int) -> list[FloatArray]:
    """A tensor grid of n points per free coordinate of ``model``'s face, flattened."""
    axes = [np.linspace(lo, hi, n) for lo, hi in model.bounds(scenario)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return [m.ravel() for m in mesh]


def face_cuts(model: FaceModel, scenario: Scenario, free: list[FloatArray]) -> FloatArray:
    """Cut rows (c1, c2, -b) at the face points with free coordinates ``free``."""
    parts = model.parts(*free, *scenario_vector(scenario))
    offset = robust_margin(parts, 0.0, 0.0, scenario.leader)
    rows = np.column_stack([parts[1], parts[2], -offset])
    return rows[np.all(np.isfinite(rows), axis=1)]


def model_cuts(models: tuple[FaceModel, ...], scenario: Scenario, grid: int) -> Cuts:
    """Cuts from a grid on each model's region (a 2-D face gets grid^2 points, 1-D grid^2,
    3-D about grid^2 too, so every region weighs alike)."""
    rows: list[FloatArray] = []
    names: list[str] = []
    for model in models:
        dims = len(model.free)
        n = max(2, round(grid ** (2.0 / dims)))
        cut = face_cuts(model, scenario, grid_points(model, scenario, n))
        rows.append(cut)
        names.extend([model.face.name] * len(cut))
    return Cuts(np.vstack(rows) if rows else np.zeros((0, 3)), tuple(names))


def sample_cuts(scenario: Scenario, *, grid: int = DEFAULT_CUT_GRID) -> Cuts:
    """Cuts from a dense grid on every face of dK (the gains of ``scenario`` are ignored)."""
    return model_cuts(scenario_face_models(scenario), scenario, grid)


def cuts_at(scenario: Scenario, face: str, polar: dict[str, float]) -> Cuts:
    """The cut of one face point given by its polar state (a counterexample)."""
    for model in scenario_face_models(scenario):
        if model.face.name == face:
            free = [np.array([polar[str(v)]]) for v in model.free]
            return Cuts(face_cuts(model, scenario, free), (face,))
    raise ValueError(f"face: got {face!r}, expected a face of dK")


def counterexample_cut(scenario: Scenario, cex: Counterexample) -> Cuts:
    """The cut of a counterexample's face point (its q converted back to polar)."""
    x, y, beta = cex.q
    polar = {
        "rho": math.hypot(x, y),
        "theta": math.atan2(y, x),
        "phi": math.remainder(math.atan2(-y, -x) - beta, 2 * math.pi),
    }
    return cuts_at(scenario, cex.face, polar)
