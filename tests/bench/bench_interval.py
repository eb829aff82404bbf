"""Benchmark of the interval branch and bound (wired into ``make bench`` by the lead).

Code generation (sympy -> interval programs, once per law) is timed apart from the
certificate itself, which is what the performance target is about. Every certificate is
timed twice in the same run: by the generated kernels (what ``certify`` runs) and by the
reference path they replace (the op-by-op interpreter, separate programs, the natural form
tried first in arb: :func:`bench_kernel.reference_path`), so the ratio is a figure of one run
on a shared machine. Both paths compute the same enclosures (the benchmark checks the box
counts and verdicts agree). The share of the arb re-check is timed apart. With
``VISCERT_BENCH_CPU=1`` the certificates are timed in CPU seconds (as in :mod:`bench_kernel`).

Rows: the package's default scenario (its law is ``los-measured``), the same formation under
the paper's ``los`` law, and issue 13's scenario (alpha 30 deg, L_s 5, r_d 2, r_0 .25, u_LM 1,
w_LM .5, k1 3, k2 2) under ``los`` and ``los-measured`` — the last is the row of issue 13's
goal "<= 50 ms, all faces, in process".
"""

from __future__ import annotations

import time
from typing import Any

from bench_kernel import CLOCK, issue_scenario, recheck_clock, reference_path
from viscert.invariance.branch_and_bound import bound_face
from viscert.invariance.margin_enclosure import face_programs
from viscert.models.numeric import face_models
from viscert.models.parameters import FollowerLaw, Gains, LawKind, Scenario, default_scenario

#: Repetitions of each timed certificate; the best is reported.
REPEATS = 5
#: The row of the package's default scenario, named by its law (now ``los-measured``).
DEFAULT_ROW = f"default scenario ({default_scenario().law.kind.value})"


def _scenarios() -> dict[str, Scenario]:
    base = default_scenario()
    tuned = Gains(k1=2.0, k2=0.8)
    los = FollowerLaw(LawKind.LOS)
    measured = FollowerLaw(LawKind.LOS_MEASURED)
    return {
        DEFAULT_ROW: base,
        "default formation, los": Scenario(base.formation, base.leader, base.gains, los),
        "default formation, los k1=2 k2=0.8": Scenario(base.formation, base.leader, tuned, los),
        "default formation, los-measured k1=2 k2=0.8": Scenario(
            base.formation, base.leader, tuned, measured
        ),
        "issue 13, los": issue_scenario(LawKind.LOS),
        "issue 13, los-measured": issue_scenario(LawKind.LOS_MEASURED),
    }


def _best(scenario: Scenario) -> dict[str, Any]:
    """The best of REPEATS runs of every face: seconds, arb re-check seconds, face results."""
    models = face_models(scenario.law.kind, scenario.include_collision)
    [bound_face(m, scenario) for m in models]  # generate the kernels before timing
    best: dict[str, Any] | None = None
    for _ in range(REPEATS):
        spent: list[float] = []
        with recheck_clock(spent):
            t0 = CLOCK()
            faces = {m.face.name: bound_face(m, scenario) for m in models}
            total = CLOCK() - t0
        if best is None or total < best["total_s"]:
            best = {
                "total_s": total,
                "arb_recheck_s": sum(spent),
                "faces": {
                    n: {"verdict": r.verdict.value, "boxes": r.boxes, "seconds": r.seconds}
                    for n, r in faces.items()
                },
            }
    assert best is not None
    return best


def benchmark(*, baseline: bool = True) -> dict[str, Any]:
    """Time the interval certificate of every face for a few scenarios.

    Return {scenario: {"codegen_s", "total_s", "arb_recheck_s", "faces": {name: {verdict,
    boxes, seconds}}}, plus, with ``baseline``, "interpreter_s", "interpreter_arb_recheck_s",
    "speedup" and "same_verdicts_and_boxes"}.
    """
    out: dict[str, Any] = {}
    for label, scenario in _scenarios().items():
        start = time.perf_counter()
        models = face_models(scenario.law.kind, scenario.include_collision)
        for m in models:
            face_programs(m.split, m.free, scenario.leader.forward_only)
        codegen = time.perf_counter() - start
        row = {"codegen_s": codegen, **_best(scenario)}
        if baseline:
            with reference_path():
                old = _best(scenario)
            same = [(f["verdict"], f["boxes"]) for f in row["faces"].values()] == [
                (f["verdict"], f["boxes"]) for f in old["faces"].values()
            ]
            row |= {
                "interpreter_s": old["total_s"],
                "interpreter_arb_recheck_s": old["arb_recheck_s"],
                "speedup": old["total_s"] / row["total_s"],
                "same_verdicts_and_boxes": same,
            }
        out[label] = row
    return out


if __name__ == "__main__":
    for name, result in benchmark().items():
        boxes = sum(r["boxes"] for r in result["faces"].values())
        print(
            f"{name}: codegen {result['codegen_s']:.2f} s, certificate "
            f"{1e3 * result['total_s']:.1f} ms (arb re-check {1e3 * result['arb_recheck_s']:.1f}"
            f" ms), {boxes} boxes; interpreter {1e3 * result['interpreter_s']:.1f} ms (arb "
            f"{1e3 * result['interpreter_arb_recheck_s']:.1f} ms): {result['speedup']:.2f}x, "
            f"same verdicts and boxes: {result['same_verdicts_and_boxes']}"
        )
        for face, r in result["faces"].items():
            print(f"    {face:24s} {r['verdict']:10s} {r['boxes']:6d} boxes {r['seconds']:.4f} s")
