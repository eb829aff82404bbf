"""Named tolerances: no small float literal inside a function under verify/, and the point
turn's angle enclosure of the leader tube (the one that guards a soundness path)."""

from __future__ import annotations

import ast
import math
from pathlib import Path
from typing import Any

import mpmath
import numpy as np
import pytest
from viscert.mission.leader_tube import point_turn_angle

ROOT = Path(__file__).resolve().parents[1]
#: A float literal below this (in magnitude, and not 0) reads as a tolerance.
TOLERANCE_LIKE = 1e-3
#: Digits of the reference asin.
REFERENCE_DPS = 50


def _inline_tolerances(tree: ast.Module) -> list[tuple[int, float]]:
    """(line, value) of every small float literal that is not a module-level assignment."""
    found = []
    for node in tree.body:
        if isinstance(node, ast.Assign | ast.AnnAssign):
            continue  # a module constant: named, with its comment above it
        for sub in ast.walk(node):
            if (
                isinstance(sub, ast.Constant)
                and isinstance(sub.value, float)
                and 0.0 < abs(sub.value) < TOLERANCE_LIKE
            ):
                found.append((sub.lineno, sub.value))
    return found


def test_no_inline_tolerance_under_verify() -> None:
    bad = [
        f"{path.relative_to(ROOT)}:{line}: {value!r}"
        for path in sorted((ROOT / "verify").rglob("*.py"))
        for line, value in _inline_tolerances(ast.parse(path.read_text(encoding="utf-8")))
    ]
    assert not bad, "name these as module constants:\n" + "\n".join(bad)


def test_the_scan_finds_an_inline_tolerance() -> None:
    code = "TOL = 1e-9\ndef f(x):\n    return abs(x) <= 1e-12\n"
    assert _inline_tolerances(ast.parse(code)) == [(3, 1e-12)]


def _exact_gamma(r_d: float, R: float) -> Any:  # an mpmath.mpf (untyped library)
    with mpmath.workdps(REFERENCE_DPS):
        return mpmath.asin(mpmath.mpf(r_d) / mpmath.mpf(R))


def _radii() -> list[tuple[float, float]]:
    rng = np.random.default_rng(7)
    pairs = [
        (float(r), float(r * f))
        for r, f in zip(rng.uniform(0.2, 3.0, 200), rng.uniform(1.0, 10.0, 200), strict=True)
    ]
    # R just above r_d: asin' = 1 / sqrt(1 - x^2) amplifies the rounding of r_d / R.
    for r_d in (0.5, 1.0, 1.5, 2.7):
        R = r_d
        for _ in range(4):
            R = math.nextafter(R, math.inf)
            pairs.append((r_d, R))
        pairs += [(r_d, r_d * (1 + 1e-14)), (r_d, r_d * (1 + 1e-9)), (r_d, 2 * r_d)]
    return [(r, R) for r, R in pairs if r < R]


def test_point_turn_angle_encloses_the_exact_angle() -> None:
    for r_d, R in _radii():
        lo, hi = point_turn_angle(r_d, R)
        exact = _exact_gamma(r_d, R)
        assert 0.0 <= lo <= exact <= hi, (r_d, R, lo, float(exact), hi)
        # ... and is tight: a few ulps of the quotient, amplified by asin'.
        x = r_d / R
        amplified = 4 * math.ulp(x) / math.sqrt(max(1.0 - x * x, math.ulp(1.0)))
        assert hi - lo <= 8 * math.ulp(hi) + amplified


@pytest.mark.parametrize("r_d", [1.5, 2.7])
def test_a_fixed_pad_would_not_enclose_it_near_r_d(r_d: float) -> None:
    """Why the enclosure is not a fixed +-1e-15 around the float asin (the earlier code):
    with R one ulp above r_d the float asin is off by ~2e-9."""
    R = math.nextafter(r_d, math.inf)
    gamma = math.asin(r_d / R)
    assert abs(float(_exact_gamma(r_d, R)) - gamma) > 1e-15
    lo, hi = point_turn_angle(r_d, R)
    assert lo <= _exact_gamma(r_d, R) <= hi
