"""Enclosures of the robust margin over boxes of a face: natural, mean-value, second-order.

The robust margin m = c0 + k1 c1 + k2 c2 + u_LM |b_u| (u_LM max(b_u, 0) for a forward-only
leader) + w_LM |b_w| is the exact maximum of hdot over the leader box (viscert.invariance.robust).
Over a box X with midpoint x_m it is enclosed three times and the three are intersected:

* natural: the interval extension of the parts, then of the formula above;
* mean value (Lebourg's theorem for Lipschitz functions): m(X) ⊆ m(x_m) + Σ_j S_j (X_j - x_mj),
  S_j = ∂c0/∂x_j + k1 ∂c1/∂x_j + k2 ∂c2/∂x_j + u_LM σ_u ∂b_u/∂x_j + w_LM σ_w ∂b_w/∂x_j with
  σ = sign(b) over X ([-1, 1] where b changes sign: Clarke's gradient of |.|) or
  (1 + sign(b_u))/2 for max(b_u, 0). Used only on boxes where every part is smooth (no sign
  switching, wrap jump or atan2 cut inside; the derivative of sign is then 0); elsewhere the
  natural form alone is used. Gradient singularities give infinite slopes, i.e. no gain
  but no loss of soundness.
* second order (Taylor's theorem with the Lagrange remainder, :func:`_taylor_program`):
  m(X) ⊆ m(x_m) + ∇m(x_m)·(X - x_m) + ½ (X - x_m)ᵀ ∇²m(X) (X - x_m), on boxes where m is C^2:
  every part smooth AND b_u, b_w of one strict sign on X or identically 0 there (their
  enclosure [0, 0]; then σ is constant and |b| is as smooth as b). Near the maximum of the
  margin, where the first-order forms overestimate by about |∇m(X)| |X - x_m| and the margin
  tolerance makes the search split, its error is of second order: on issue 13's
  ``los-measured`` scenario the front face needs 287 boxes instead of 511.

The same programs run on both interval backends, linked into one
(:func:`fused_program`), so the float search and the arb re-check compute the same
enclosure. tests/test_interval_taylor.py tries to break the second-order form (dense
points, sign changes of b, boxes where the margin is > 0).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from flint import arb, ctx
from viscert.arithmetic import interval_codegen
from viscert.arithmetic.arb import (
    ARB_PRECISION,
    ArbInterval,
    ArbIntervals,
    arb_box,
    arb_intersect,
    arb_point,
)
from viscert.arithmetic.interval import Interval, NumpyIntervals, intersect, point
from viscert.arithmetic.interval_codegen import (
    IntervalBackend,
    Program,
    compile_program,
    link,
    run,
)
from viscert.arithmetic.interval_kernel import one_box
from viscert.arithmetic.interval_scalar import SCALAR_ROWS
from viscert.models.derivation_cache import cached
from viscert.models.numeric_forms import FaceModel

if TYPE_CHECKING:  # sympy only where programs are generated (a warm cache holds them)
    import sympy as sp
    from viscert.models.lie import AffineSplit


@dataclass(frozen=True)
class FacePrograms:
    """Interval programs of one face: the parts and, if available, their gradients."""

    #: The names of the free coordinates.
    free: tuple[str, ...]
    parts: Program
    #: Outputs ordered part-major: d(part i)/d(free j) at index i * len(free) + j.
    gradients: Program | None
    natural: Program
    mean_value: Program
    #: The parts then the gradients in ONE program (shared subtrees computed once): the float
    #: search runs it on the boxes and their midpoints stacked (None: no gradients).
    combined: Program | None = None
    #: Second derivatives, part-major: d2(part i)/d(free j)d(free k), j <= k in the order of
    #: :func:`hessian_pairs`, at index i * len(pairs) + pair (None: no second-order form).
    hessians: Program | None = None
    #: The second-order (Taylor) form of the margin from those enclosures.
    taylor: Program | None = None
    #: Every program of the enclosure linked into one (:func:`fused_program`): the fast paths
    #: run it once per batch or box (None: no gradients).
    fused: Program | None = None
    #: The fused program without the second-order form (:meth:`first_order`).
    fused_first: Program | None = None

    def first_order(self) -> FacePrograms:
        """These programs without the second-order form: cheaper per box, for boxes not yet
        proved (the second-order form pays where the margin tolerance makes the search split
        boxes already proved)."""
        if self.taylor is None:
            return self
        return dataclasses.replace(self, taylor=None, fused=self.fused_first)


@cache
def face_programs(
    split: AffineSplit, free: tuple[sp.Symbol, ...], forward_only: bool
) -> FacePrograms:
    """Generate (once per face, law and leader kind) every program the enclosure needs.

    Read from the per-machine derivation cache when it holds them (the gradients are seconds
    of sympy over all faces); keyed by the split, this module and the interval code generator.
    """
    import sympy as sp

    name = (
        "face_programs",
        tuple(sp.srepr(p) for p in split.parts()),
        tuple(sp.srepr(v) for v in free),
        forward_only,
    )
    return cached(name, lambda: _generate(split, free, forward_only), sources=_SOURCES)


#: The sources outside the models that shape the programs (they join the cache key).
_SOURCES = (__file__, interval_codegen.__file__)


@cache
def model_programs(model: FaceModel, forward_only: bool) -> FacePrograms:
    """:func:`face_programs` of a face model; for a face of
    :func:`viscert.models.numeric_forms.face_models` looked up by its law and name, so that a
    warm derivation cache gives them without building (or importing) anything symbolic."""
    if model.law is None:
        return face_programs(model.split, model.free, forward_only)
    kind, include_collision = model.law
    name = ("model_programs", kind.value, include_collision, model.name, forward_only)
    return cached(
        name, lambda: face_programs(model.split, model.free, forward_only), sources=_SOURCES
    )


def _generate(split: AffineSplit, free: tuple[sp.Symbol, ...], forward_only: bool) -> FacePrograms:
    from viscert.models import symbols as s

    args = free + s.SCENARIO
    parts = compile_program(split.parts(), args)
    hessians = taylor = second = None
    try:
        grads = [_derivative(p, v) for p in split.parts() for v in free]
        gradients: Program | None = compile_program(grads, args)
        combined: Program | None = compile_program([*split.parts(), *grads], args)
    except NotImplementedError:
        gradients = combined = None  # an unsupported node in a derivative: natural form only
    if combined is not None:
        d = len(free)
        try:
            hess = [
                _derivative(grads[i * d + j], free[k])
                for i in range(len(split.parts()))
                for j, k in hessian_pairs(d)
            ]
            hessians = compile_program(hess, args)
            second = compile_program([*split.parts(), *grads, *hess], args)
            taylor = _taylor_program(d, forward_only)
        except NotImplementedError:
            hessians = taylor = second = None  # first-order forms only
    natural, mean_value = _margin_programs(len(free), forward_only)
    names = tuple(str(v) for v in free)
    programs = FacePrograms(
        names, parts, gradients, natural, mean_value, combined, hessians, taylor
    )
    if combined is None:
        return programs
    scenario = tuple(str(a) for a in s.SCENARIO)
    fused = fused_program(programs, second or combined, scenario)
    first = fused_program(dataclasses.replace(programs, taylor=None), combined, scenario)
    return dataclasses.replace(programs, fused=fused, fused_first=first)


def fused_program(programs: FacePrograms, on_box: Program, scenario: tuple[str, ...]) -> Program:
    """The enclosure's programs linked into one (:func:`viscert.arithmetic.interval_codegen.link`)
    on (X, centre, scenario, gains): ``on_box`` (the parts, gradients and, if any, second
    derivatives) over X, the parts and gradients at the centre, the natural form over X and at
    the centre, the mean-value form, then the second-order form. Outputs: the parts over X
    (their smooth flags are the forms' precondition), the natural form, the margin at the
    centre, the slopes, the mean-value form, then the second-order form if any."""
    combined = cast(Program, programs.combined)
    d, n_parts, n_scen = len(programs.free), len(programs.parts.outputs), len(scenario)
    n_grads = n_parts * d
    box = [(-1, j) for j in range(d)]
    mid = [(-1, d + j) for j in range(d)]
    consts = [(-1, 2 * d + k) for k in range(n_scen)]
    gains = [(-1, 2 * d + n_scen + g) for g in range(4)]
    parts_box = [(0, i) for i in range(n_parts)]
    grads_box = [(0, n_parts + i) for i in range(n_grads)]
    steps: list[tuple[Program, list[tuple[int, int]]]] = [
        (on_box, box + consts),
        # at the centre: the parts, and the gradients only for the second-order form
        (combined if programs.taylor is not None else programs.parts, mid + consts),
        (programs.natural, parts_box + gains),
        (programs.natural, [(1, i) for i in range(n_parts)] + gains),
        (programs.mean_value, parts_box + grads_box + [(3, 0)] + box + mid + gains),
    ]
    outputs = [*parts_box, (2, 0), (3, 0), *[(4, j) for j in range(d + 1)]]
    if programs.taylor is not None:
        grads_mid = [(1, n_parts + i) for i in range(n_grads)]
        n_hess = len(on_box.outputs) - n_parts - n_grads
        hess_box = [(0, n_parts + n_grads + i) for i in range(n_hess)]
        inputs = parts_box + grads_mid + hess_box + [(3, 0)] + box + mid + gains
        steps.append((programs.taylor, inputs))
        outputs.append((5, 0))
    names = (
        *(f"X_{j}" for j in range(d)),
        *(f"M_{j}" for j in range(d)),
        *scenario,
        *programs.natural.args[n_parts:],
    )
    return link(names, steps, outputs)


def hessian_pairs(dim: int) -> tuple[tuple[int, int], ...]:
    """The (j, k), j <= k, of the second derivatives a program holds, in their order."""
    return tuple((j, k) for j in range(dim) for k in range(j, dim))


def _derivative(expr: sp.Expr, v: sp.Symbol) -> sp.Expr:
    """d expr / dv with the derivative of sign() set to 0.

    Exact on boxes where no sign() argument vanishes, the only boxes on which the
    mean-value form is used (the ``smooth`` flags of the parts program).
    """
    import sympy as sp

    dexpr = sp.diff(expr, v).replace(sp.DiracDelta, lambda *_: sp.Integer(0))
    return cast(  # sympy's stubs type replace() as Basic; a derivative of an Expr is one
        sp.Expr,
        dexpr.replace(
            lambda e: isinstance(e, sp.Derivative) and isinstance(e.expr, sp.sign),
            lambda e: sp.Integer(0),
        ),
    )


@cache
def _margin_programs(dim: int, forward_only: bool) -> tuple[Program, Program]:
    """The margin formula on part enclosures, and the slopes S_j then the mean-value form."""
    import sympy as sp
    from viscert.models import symbols as s

    part_syms = sp.symbols("P_c0 P_c1 P_c2 P_bu P_bw", real=True)
    at_mid = sp.Symbol("P_mid", real=True)
    gain_syms = (s.k1, s.k2, s.u_LM, s.w_LM)
    c0, c1, c2, b_u, b_w = part_syms
    u_term = sp.Max(b_u, 0) if forward_only else sp.Abs(b_u)
    margin = c0 + s.k1 * c1 + s.k2 * c2 + s.u_LM * u_term + s.w_LM * sp.Abs(b_w)
    natural = compile_program([margin], part_syms + gain_syms)
    grads = [[sp.Symbol(f"G_{i}_{j}", real=True) for j in range(dim)] for i in range(5)]
    box = sp.symbols(f"X_0:{dim}", real=True)
    mid = sp.symbols(f"M_0:{dim}", real=True)
    # Clarke's gradient of |b| is sign(b) grad b, of max(b, 0) it is (1 + sign(b))/2 grad b.
    sigma_u = (1 + sp.sign(b_u)) / 2 if forward_only else sp.sign(b_u)
    weights = (1, s.k1, s.k2, s.u_LM * sigma_u, s.w_LM * sp.sign(b_w))
    slopes = [sp.Add(*(w * grads[i][j] for i, w in enumerate(weights))) for j in range(dim)]
    form = at_mid + sp.Add(*(slopes[j] * (box[j] - mid[j]) for j in range(dim)))
    flat = tuple(g for row in grads for g in row)
    inputs = part_syms + flat + (at_mid,) + box + mid + gain_syms
    mean_value = compile_program([*slopes, form], inputs)
    return natural, mean_value


@cache
def _taylor_program(dim: int, forward_only: bool) -> Program:
    """The second-order form of the margin over a box X with centre c (Taylor's theorem with
    the Lagrange remainder, valid where the margin is C^2 on X):

        m(X) ⊆ m(c) + Σ_j g_j (X_j - c_j) + ½ Σ_j h_jj (X_j - c_j)^2
                    + Σ_{j<k} h_jk (X_j - c_j)(X_k - c_k),

    g = Σ_i w_i ∇p_i(c) the gradient at the centre, h = Σ_i w_i ∇²p_i(X) the Hessian over X,
    w = (1, k1, k2, u_LM σ_u, w_LM σ_w) with σ = sign(b) over X (or (1 + sign(b_u))/2 for
    max(b_u, 0)). The margin is C^2 on X only where every part is and σ is constant: the form
    is used only where the parts' smooth flags AND this program's own flag (no sign() switch:
    b_u and b_w keep one strict sign on X) hold. Near a maximum, where the first-order forms
    overestimate by about |∇m(X)| |X - c|, the Hessian term has the sign of the curvature, so
    far fewer boxes reach the margin tolerance.
    """
    import sympy as sp
    from viscert.models import symbols as s

    part_syms = sp.symbols("P_c0 P_c1 P_c2 P_bu P_bw", real=True)
    pairs = hessian_pairs(dim)
    grads = [[sp.Symbol(f"G_{i}_{j}", real=True) for j in range(dim)] for i in range(5)]
    hess = [[sp.Symbol(f"H_{i}_{j}_{k}", real=True) for j, k in pairs] for i in range(5)]
    at_mid = sp.Symbol("P_mid", real=True)
    box = sp.symbols(f"X_0:{dim}", real=True)
    mid = sp.symbols(f"M_0:{dim}", real=True)
    gain_syms = (s.k1, s.k2, s.u_LM, s.w_LM)
    _, _, _, b_u, b_w = part_syms
    sigma_u = (1 + sp.sign(b_u)) / 2 if forward_only else sp.sign(b_u)
    weights = (1, s.k1, s.k2, s.u_LM * sigma_u, s.w_LM * sp.sign(b_w))
    offsets = [box[j] - mid[j] for j in range(dim)]
    form = at_mid
    for j in range(dim):
        form += sp.Add(*(w * grads[i][j] for i, w in enumerate(weights))) * offsets[j]
    for p, (j, k) in enumerate(pairs):
        h = sp.Add(*(w * hess[i][p] for i, w in enumerate(weights)))
        form += h * offsets[j] ** 2 / 2 if j == k else h * offsets[j] * offsets[k]
    flat_g = tuple(g for row in grads for g in row)
    flat_h = tuple(h for row in hess for h in row)
    inputs = part_syms + flat_g + flat_h + (at_mid,) + box + mid + gain_syms
    return compile_program([form], inputs)


def _definite_ends(lo: Any, hi: Any) -> Any:
    """Where b keeps one strict sign over the box, or is identically 0 there (its enclosure is
    [0, 0]): then |b| and max(b, 0) are as smooth as b (numpy arrays, floats or arb numbers)."""
    return (lo > 0) | (hi < 0) | ((lo == 0) & (hi == 0))


def _definite(parts: Sequence[Any]) -> Any:
    """:func:`_definite_ends` of both leader coefficients b_u, b_w (the last two parts): the
    condition, beyond smooth parts, for the margin to be C^2 on the box."""
    (u_lo, u_hi), (w_lo, w_hi) = parts[-2], parts[-1]
    return _definite_ends(u_lo, u_hi) & _definite_ends(w_lo, w_hi)


def _enclose(
    backend: IntervalBackend,
    programs: FacePrograms,
    box: Sequence[Any],
    mid: Sequence[Any],
    scenario: Sequence[Any],
    gains: Sequence[Any],
) -> tuple[Any, Any, list[Any], Any, Any, Any, Any]:
    """(natural form over box, mean-value form, slopes, validity of both, margin at mid,
    second-order form, its validity).

    The mean-value form and the slopes are meaningful only where ``valid`` is True, the
    second-order form only where its own validity is.
    """
    parts_box, smooth = run(programs.parts, backend, [*box, *scenario])
    parts_mid, _ = run(programs.parts, backend, [*mid, *scenario])
    (natural,), _ = run(programs.natural, backend, [*parts_box, *gains])
    (at_mid,), _ = run(programs.natural, backend, [*parts_mid, *gains])
    if programs.gradients is None:
        return natural, natural, [], False, at_mid, natural, False
    grads, _ = run(programs.gradients, backend, [*box, *scenario])
    inputs = [*parts_box, *grads, at_mid, *box, *mid, *gains]
    *slopes, mean_value = run(programs.mean_value, backend, inputs)[0]
    valid: Any = True
    for flag in smooth:
        valid = valid & flag
    if programs.hessians is None or programs.taylor is None:
        return natural, mean_value, slopes, valid, at_mid, natural, False
    hess, _ = run(programs.hessians, backend, [*box, *scenario])
    grads_mid, _ = run(programs.gradients, backend, [*mid, *scenario])
    inputs = [*parts_box, *grads_mid, *hess, at_mid, *box, *mid, *gains]
    (taylor,), _ = run(programs.taylor, backend, inputs)
    return natural, mean_value, slopes, valid, at_mid, taylor, valid & _definite(parts_box)


def _layout(programs: FacePrograms) -> tuple[int, int]:
    """(number of parts, number of free coordinates) of the fused program's outputs: the parts
    over the box, the natural form, the margin at the centre, the slopes, the mean-value form,
    then (with second derivatives) the second-order form."""
    return len(programs.parts.outputs), len(programs.free)


def _enclose_stacked(
    programs: FacePrograms,
    lo: np.ndarray,
    hi: np.ndarray,
    mid: np.ndarray,
    consts: Sequence[Interval],
    gains: Sequence[Interval],
) -> tuple[Interval, Interval, list[Interval], Any, Interval, Interval, Any]:
    """:func:`_enclose` on numpy by ONE run of the fused program (:func:`fused_program`).

    Its instructions are those of the separate programs, unchanged and in order, and numpy's
    operations are elementwise: every enclosure is the one the separate runs compute.
    """
    fused = programs.fused
    box = [Interval(lo[:, j], hi[:, j]) for j in range(lo.shape[1])]
    centre = [point(mid[:, j]) for j in range(lo.shape[1])]
    if fused is None or programs.combined is None:  # combined=None: the reference path
        return _enclose(NumpyIntervals, programs, box, centre, consts, gains)
    outputs, smooth = run(fused, NumpyIntervals, [*box, *centre, *consts, *gains])
    n_parts, d = _layout(programs)
    natural, at_mid = outputs[n_parts], outputs[n_parts + 1]
    slopes, mean_value = outputs[n_parts + 2 : n_parts + 2 + d], outputs[n_parts + 2 + d]
    valid: Any = True
    for flag in smooth[:n_parts]:
        valid = valid & flag
    if programs.taylor is None:
        return natural, mean_value, slopes, valid, at_mid, natural, False
    taylor = outputs[n_parts + 3 + d]
    return natural, mean_value, slopes, valid, at_mid, taylor, valid & _definite(outputs[:n_parts])


def _enclose_small(
    programs: FacePrograms,
    lo: np.ndarray,
    hi: np.ndarray,
    mid: np.ndarray,
    scenario: Sequence[float],
    gains: Sequence[float],
) -> tuple[Interval, Interval, list[Interval], Any, Interval, Interval, Any]:
    """:func:`_enclose_stacked` box by box on Python floats (the one-box function of the fused
    program, :func:`viscert.arithmetic.interval_kernel.one_box`: NumpyIntervals' values
    without numpy's per-call overhead, which on a few boxes is most of the certificate's
    time)."""
    fused = cast(Program, programs.fused)
    enclose = one_box(fused)
    n_parts, d = _layout(programs)
    n_out = len(fused.outputs)
    taylor = programs.taylor is not None
    consts = [v for c in scenario for v in (float(c), float(c))]
    weights = [v for g in gains for v in (float(g), float(g))]
    rows = []
    for b_lo, b_hi, m in zip(lo.tolist(), hi.tolist(), mid.tolist(), strict=True):
        box = [v for pair in zip(b_lo, b_hi, strict=True) for v in pair]
        centre = [v for c in m for v in (c, c)]
        values = enclose(*box, *centre, *consts, *weights)
        smooth = all(values[2 * n_out : 2 * n_out + n_parts])
        b_u, b_w = values[2 * n_parts - 4 : 2 * n_parts - 2], values[2 * n_parts - 2 : 2 * n_parts]
        definite = taylor and smooth and _definite_ends(*b_u) and _definite_ends(*b_w)
        rows.append((*values[2 * n_parts : 2 * n_out], smooth, definite))
    columns = [np.array(c) for c in zip(*rows, strict=True)]

    def column(k: int) -> Interval:  # output k after the parts
        return Interval(columns[2 * k], columns[2 * k + 1])

    natural = column(0)
    return (
        natural,
        column(2 + d),
        [column(2 + j) for j in range(d)],
        columns[-2].astype(bool),
        column(1),
        column(3 + d) if taylor else natural,
        columns[-1].astype(bool),
    )


def _full(a: Any, n: int) -> np.ndarray:
    """``a`` as an array of n rows: itself when it already is one (np.broadcast_to costs
    ~5 us, called a dozen times per pass on batches of a few boxes)."""
    if isinstance(a, np.ndarray) and a.shape == (n,):
        return a
    return np.broadcast_to(a, (n,))


def _float_pass(
    programs: FacePrograms,
    lo: np.ndarray,
    hi: np.ndarray,
    scenario: Sequence[float],
    gains: Sequence[float],
) -> tuple[Interval, Interval, list[Interval], np.ndarray, np.ndarray]:
    """(enclosure, at the midpoints, slopes, where the monotonicity test applies: the
    mean-value form is valid and the second-order form is not, natural form's upper bound)."""
    n, _ = lo.shape
    mid = 0.5 * (lo + hi)
    if (
        programs.combined is not None
        and programs.fused is not None
        and 0 < n <= SCALAR_ROWS
        and np.isfinite(lo).all()
        and (np.isfinite(hi).all())
    ):
        natural, mean_value, slopes, valid, at_mid, taylor, t_valid = _enclose_small(
            programs, lo, hi, mid, scenario, gains
        )
    else:
        natural, mean_value, slopes, valid, at_mid, taylor, t_valid = _enclose_stacked(
            programs, lo, hi, mid, [point(v) for v in scenario], [point(g) for g in gains]
        )
    valid, t_valid = _full(valid, n), _full(t_valid, n)
    tight = intersect(natural, mean_value)
    out_lo = _full(np.where(valid, tight.lo, natural.lo), n)
    out_hi = _full(np.where(valid, tight.hi, natural.hi), n)
    # fmax / fmin: a NaN endpoint of the second-order form is no bound (and never wins)
    out = Interval(
        np.where(t_valid, np.fmax(out_lo, _full(taylor.lo, n)), out_lo),
        np.where(t_valid, np.fmin(out_hi, _full(taylor.hi, n)), out_hi),
    )
    at_mid = Interval(_full(at_mid.lo, n), _full(at_mid.hi, n))
    # the monotonicity test (enclose_float_forms) where the second-order form is not valid:
    # where it is, the test's second pass costs more than the boxes it saves
    return out, at_mid, slopes, valid & ~t_valid, _full(natural.hi, n)


def enclose_float(
    programs: FacePrograms,
    lo: np.ndarray,
    hi: np.ndarray,
    scenario: Sequence[float],
    gains: Sequence[float],
) -> tuple[Interval, Interval]:
    """Enclosures of the robust margin over boxes [lo, hi] (n x d) and at their midpoints.

    Sound under outward rounding, up to libm's documented accuracy (LIBM_ULPS). The
    upper bound uses the monotonicity test: where a slope S_j has one sign on the box, the
    maximum lies on the face x_j = hi_j (or lo_j), which is enclosed again.
    """
    out, at_mid, _ = enclose_float_forms(programs, lo, hi, scenario, gains)
    return out, at_mid


def enclose_float_forms(
    programs: FacePrograms,
    lo: np.ndarray,
    hi: np.ndarray,
    scenario: Sequence[float],
    gains: Sequence[float],
) -> tuple[Interval, Interval, np.ndarray]:
    """:func:`enclose_float`, plus the upper bound of the natural form alone on each box (the
    branch and bound tells the arb re-check which form to try first)."""
    out, at_mid, slopes, monotone, natural_hi = _float_pass(programs, lo, hi, scenario, gains)
    if not slopes:
        return out, at_mid, natural_hi
    n = monotone.shape[0]
    up = np.stack([monotone & (_full(sl.lo, n) > 0.0) for sl in slopes], axis=1)
    down = np.stack([monotone & (_full(sl.hi, n) < 0.0) for sl in slopes], axis=1)
    rows = np.flatnonzero(np.any(up | down, axis=1))
    if rows.size:
        r_lo = np.where(up[rows], hi[rows], lo[rows])
        r_hi = np.where(down[rows], lo[rows], hi[rows])
        reduced = _float_pass(programs, r_lo, r_hi, scenario, gains)[0]
        upper = out.hi.copy()
        upper[rows] = np.minimum(upper[rows], reduced.hi)
        out = Interval(out.lo, upper)
    return out, at_mid, natural_hi


def _enclose_arb_combined(
    programs: FacePrograms,
    box: Sequence[ArbInterval],
    mid: Sequence[ArbInterval],
    consts: Sequence[ArbInterval],
    gains: Sequence[ArbInterval],
) -> tuple[ArbInterval, ArbInterval, list[ArbInterval], bool, ArbInterval, ArbInterval, bool]:
    """:func:`_enclose` in arb by one run of the fused program (shared subtrees computed
    once; the same values as separate runs)."""
    fused = programs.fused
    if fused is None or programs.combined is None:  # combined=None: the reference path
        return _enclose(ArbIntervals, programs, box, mid, consts, gains)
    outputs, smooth = run(fused, ArbIntervals, [*box, *mid, *consts, *gains])
    n_parts, d = _layout(programs)
    natural, at_mid = outputs[n_parts], outputs[n_parts + 1]
    slopes, mean_value = outputs[n_parts + 2 : n_parts + 2 + d], outputs[n_parts + 2 + d]
    valid = all(smooth[:n_parts])
    if programs.taylor is None:
        return natural, mean_value, slopes, valid, at_mid, natural, False
    taylor = outputs[n_parts + 3 + d]
    return (
        natural,
        mean_value,
        slopes,
        valid,
        at_mid,
        taylor,
        valid and _definite(outputs[:n_parts]),
    )


@lru_cache(maxsize=1024)
def _arb_points(values: tuple[float, ...]) -> tuple[ArbInterval, ...]:
    """The degenerate arb intervals of the scenario constants or gains: the same for every box
    of a face, so made once (arb numbers are immutable; a point stays lo is hi)."""
    return tuple(arb_point(v) for v in values)


def _arb_pass(
    programs: FacePrograms,
    lo: Sequence[float],
    hi: Sequence[float],
    scenario: Sequence[float],
    gains: Sequence[float],
) -> tuple[ArbInterval, ArbInterval, list[ArbInterval], bool]:
    box = [arb_box(a, b) for a, b in zip(lo, hi, strict=True)]
    mid = [arb_point(0.5 * (a + b)) for a, b in zip(lo, hi, strict=True)]
    natural, mean_value, slopes, valid, at_mid, taylor, t_valid = _enclose_arb_combined(
        programs,
        box,
        mid,
        _arb_points(tuple(scenario)),
        _arb_points(tuple(gains)),
    )
    out = arb_intersect(natural, mean_value) if valid else natural
    if t_valid:  # a NaN endpoint of the second-order form is no bound (as fmin in floats)
        out = ArbInterval(
            out.lo.max(taylor.lo) if taylor.lo.is_finite() else out.lo,
            out.hi.min(taylor.hi) if taylor.hi.is_finite() else out.hi,
        )
    return out, at_mid, slopes, bool(valid) and not t_valid  # as in _float_pass


def enclose_arb(
    programs: FacePrograms,
    lo: Sequence[float],
    hi: Sequence[float],
    scenario: Sequence[float],
    gains: Sequence[float],
) -> tuple[ArbInterval, ArbInterval]:
    """Guaranteed enclosures of the robust margin over one box and at its float midpoint.

    The same forms as :func:`enclose_float` (monotonicity test included), in arb.
    """
    return _enclose_arb(programs, lo, hi, scenario, gains, enough=None)


def _enclose_arb(
    programs: FacePrograms,
    lo: Sequence[float],
    hi: Sequence[float],
    scenario: Sequence[float],
    gains: Sequence[float],
    *,
    enough: float | None,
) -> tuple[ArbInterval, ArbInterval]:
    """:func:`enclose_arb`; with ``enough`` set, the monotonicity test's second pass is skipped
    when the first pass already gives an upper bound < 0 and <= ``enough`` (the bound is then
    that of the first pass: still guaranteed, possibly less tight than the second's)."""
    with ctx.workprec(ARB_PRECISION):
        out, at_mid, slopes, valid = _arb_pass(programs, lo, hi, scenario, gains)
        if enough is not None and out.hi < 0 and out.hi <= enough:
            return out, at_mid
        if valid and any(sl.lo > 0 or sl.hi < 0 for sl in slopes):
            r_lo = [b if sl.lo > 0 else a for a, b, sl in zip(lo, hi, slopes, strict=True)]
            r_hi = [a if sl.hi < 0 else b for a, b, sl in zip(lo, hi, slopes, strict=True)]
            reduced, _, _, _ = _arb_pass(programs, r_lo, r_hi, scenario, gains)
            out = ArbInterval(out.lo, out.hi.min(reduced.hi))
    return out, at_mid


def arb_upper(
    programs: FacePrograms,
    lo: Sequence[float],
    hi: Sequence[float],
    scenario: Sequence[float],
    gains: Sequence[float],
    *,
    accept: float,
    natural_first: bool = True,
) -> arb:
    """A guaranteed upper bound of the robust margin over one box (an exact arb number).

    Tries the cheap natural form first (unless ``natural_first`` is False: the float search
    saw it fail) and keeps it when it is < 0 and <= ``accept``; otherwise the full form of
    :func:`enclose_arb`, which is never looser, and whose second (monotonicity) pass runs only
    when the first does not already give such a bound.
    """
    if not natural_first:
        return _enclose_arb(programs, lo, hi, scenario, gains, enough=accept)[0].hi
    with ctx.workprec(ARB_PRECISION):
        box = [arb_box(a, b) for a, b in zip(lo, hi, strict=True)]
        consts = _arb_points(tuple(scenario))
        parts_box, _ = run(programs.parts, ArbIntervals, [*box, *consts])
        weights = _arb_points(tuple(gains))
        (natural,), _ = run(programs.natural, ArbIntervals, [*parts_box, *weights])
        if natural.hi < 0 and natural.hi <= accept:
            return natural.hi
    return _enclose_arb(programs, lo, hi, scenario, gains, enough=accept)[0].hi
