"""Box tubes of an ODE with bounded inputs: Müller's theorem, one step of h at a time.

For x' = f(x, d), d in a box D, boxes B(t) = [lo(t), hi(t)] linear on each step with

    lo_i'  <=  min { f_i(x, d) : x in B(tau), x_i = lo_i(tau), d in D }
    hi_i'  >=  max { f_i(x, d) : x in B(tau), x_i = hi_i(tau), d in D }

hold every solution that starts in B(0) (Müller 1926: a solution leaving through face i would
cross lo_i with a slope below lo_i'; the slopes carry a strict slack ``STRICT_SLACK``, so the
non-strict case does not arise). One step encloses each face by interval arithmetic
(outward rounded, :mod:`viscert.arithmetic.interval`) over a *slab*: the step's tube hull with
coordinate i confined to where lo_i(tau) can be. The slab is guessed, the slope found on it
is accepted only if its path stays inside the guess, else the guess is widened and the step
redone -- the trap this avoids is enclosing the face at t_n only, which is not sound.

sign() switches enter as their Filippov set [-1, 1] *including* the switching surface
(:class:`FilippovIntervals`): a Filippov solution may slide on it. The right-hand side is an
interval :class:`viscert.arithmetic.interval_codegen.Program` of (*state, *inputs); inputs are
given per
step as (lo, hi) pairs (constants as (c, c)).
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from viscert.arithmetic.interval import Interval, NumpyIntervals
from viscert.arithmetic.interval_codegen import Program, run

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Strict slack on every face slope [state units / s] (far above one ulp per step).
STRICT_SLACK = 1e-9
#: Pieces per free coordinate when a face slab is enclosed (tighter than one box).
SLAB_SPLITS = 2
#: Re-tries of one step with a widened slab guess before giving up.
MAX_SLAB_TRIES = 16
#: Relative and absolute widening of a slab guess that was too narrow.
GUESS_GROWTH, GUESS_FLOOR = 0.5, 1e-6


class FilippovIntervals(NumpyIntervals):
    """:class:`NumpyIntervals` whose sign() is [-1, 1] wherever the box touches 0.

    The plain backend gives sign([0, e]) = [0, 1]: right for a function value, but a
    Filippov solution *on* the switching surface may use any value of the hull.
    """

    @staticmethod
    def sign(a: Interval) -> tuple[Interval, NDArray[np.bool_]]:
        lo = np.where(a.lo > 0.0, 1.0, -1.0)
        hi = np.where(a.hi < 0.0, -1.0, 1.0)
        return Interval(lo, hi), (a.lo > 0.0) | (a.hi < 0.0)


def _down(x: FloatArray) -> FloatArray:
    return np.nextafter(x, -np.inf)


def _up(x: FloatArray) -> FloatArray:
    return np.nextafter(x, np.inf)


@functools.cache
def _slab_layout(n: int) -> tuple[IntArray, IntArray, IntArray]:
    """Index tables of :func:`_slabs` for n coordinates: per box row, its face f, the
    coordinate f // 2 it pins, and per coordinate the piece of the cut table it takes (0 on
    the pinned one), in the order faces x product(range(SLAB_SPLITS), repeat=n - 1)."""
    faces, pinned, pieces = [], [], []
    for f in range(2 * n):
        i = f // 2
        others = [j for j in range(n) if j != i]
        for combo in itertools.product(range(SLAB_SPLITS), repeat=n - 1):
            row = [0] * n
            for j, k in zip(others, combo, strict=True):
                row[j] = k
            faces.append(f)
            pinned.append(i)
            pieces.append(row)
    return np.array(faces), np.array(pinned), np.array(pieces, dtype=np.intp).reshape(-1, n)


def _slabs(
    tube_lo: FloatArray, tube_hi: FloatArray, faces: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Boxes (lo, hi), shape (2 n SLAB_SPLITS**(n-1), n): the face slabs, subdivided.

    ``faces[f] = (start, end)`` of coordinate f // 2 on face f (even: lower, odd: upper).
    Adjacent pieces share their computed end points, so the pieces cover the slab. Built by
    indexing one cut table (:func:`_slab_layout`): the same floats as a loop over the boxes.
    """
    n = tube_lo.size
    cuts = np.empty((n, SLAB_SPLITS + 1))
    cuts[:, 0], cuts[:, -1] = tube_lo, tube_hi
    for k in range(1, SLAB_SPLITS):
        cuts[:, k] = tube_lo + (k / SLAB_SPLITS) * (tube_hi - tube_lo)
    face, pinned, piece = _slab_layout(n)
    columns = np.arange(n)[None, :]
    box_lo, box_hi = cuts[columns, piece], cuts[columns, piece + 1]
    rows = np.arange(face.size)
    box_lo[rows, pinned], box_hi[rows, pinned] = faces[face, 0], faces[face, 1]
    return box_lo, box_hi


def _face_slopes(
    program: Program,
    box_lo: FloatArray,
    box_hi: FloatArray,
    inputs: Sequence[tuple[float, float]],
) -> tuple[FloatArray, FloatArray]:
    """(min f_i over the lower slabs of i, max f_i over the upper slabs of i) for every i."""
    rows, n = box_lo.shape
    state = [Interval(box_lo[:, j], box_hi[:, j]) for j in range(n)]
    ones = np.ones(rows)
    extra = [Interval(ones * lo, ones * hi) for lo, hi in inputs]
    rates, _ = run(program, FilippovIntervals, [*state, *extra])
    per_face = rows // (2 * n)
    lower, upper = np.empty(n), np.empty(n)
    for i in range(n):
        lows = rates[i].lo[(2 * i) * per_face : (2 * i + 1) * per_face]
        highs = rates[i].hi[(2 * i + 1) * per_face : (2 * i + 2) * per_face]
        lower[i] = -np.inf if np.isnan(lows).any() else lows.min()
        upper[i] = np.inf if np.isnan(highs).any() else highs.max()
    return lower, upper


def _ranges(
    lo: FloatArray, hi: FloatArray, h: float, guess: tuple[FloatArray, ...]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(tube_lo, tube_hi, faces) for slope guesses (a_lo, b_lo, a_hi, b_hi), outward rounded."""
    a_lo, b_lo, a_hi, b_hi = guess
    n = lo.size
    faces = np.empty((2 * n, 2))
    faces[0::2, 0], faces[0::2, 1] = _down(lo + h * a_lo), _up(lo + h * b_lo)
    faces[1::2, 0], faces[1::2, 1] = _down(hi + h * a_hi), _up(hi + h * b_hi)
    return faces[0::2, 0], faces[1::2, 1], faces


def lift(
    program: Program,
    lo: FloatArray,
    hi: FloatArray,
    h: float,
    inputs: Sequence[tuple[float, float]],
) -> tuple[FloatArray, FloatArray] | None:
    """The box after one step of h from [lo, hi] (module docstring); None if no guess held.

    The accepted slopes s satisfy a <= s <= b of the guess whose slabs were enclosed, so the
    faces' paths stay inside those slabs and every B(tau) of the step inside the tube hull.
    """
    n = lo.size
    zero = np.zeros(n)
    m, M = _face_slopes(program, *_slabs(*_ranges(lo, hi, 0.0, (zero,) * 4)), inputs)
    # First guess of the slope ranges [a, b] (a <= 0 <= b) of the lower and upper faces.
    a_lo = np.minimum(m, 0.0) - GUESS_GROWTH * np.abs(m) - GUESS_FLOOR
    b_lo = np.maximum(m, 0.0) + GUESS_FLOOR
    a_hi = np.minimum(M, 0.0) - GUESS_FLOOR
    b_hi = np.maximum(M, 0.0) + GUESS_GROWTH * np.abs(M) + GUESS_FLOOR
    for _ in range(MAX_SLAB_TRIES):
        guess = (a_lo, b_lo, a_hi, b_hi)
        if not np.all(np.isfinite(guess)):
            return None
        m, M = _face_slopes(program, *_slabs(*_ranges(lo, hi, h, guess)), inputs)
        s_lo = np.minimum(m - STRICT_SLACK, b_lo)
        s_hi = np.maximum(M + STRICT_SLACK, a_hi)
        ok_lo, ok_hi = s_lo >= a_lo, s_hi <= b_hi
        if ok_lo.all() and ok_hi.all():
            new_lo, new_hi = _down(lo + h * s_lo), _up(hi + h * s_hi)
            return (new_lo, new_hi) if np.all(new_lo <= new_hi) else None
        a_lo = np.where(ok_lo, a_lo, s_lo - GUESS_GROWTH * np.abs(s_lo) - GUESS_FLOOR)
        b_hi = np.where(ok_hi, b_hi, s_hi + GUESS_GROWTH * np.abs(s_hi) + GUESS_FLOOR)
    return None
