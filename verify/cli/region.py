"""``viscert region``: the certified (k1, k2) region, k2_min and the least k1 at one k2.

The scenario options of ``viscert certify`` (without the gains), plus ``--k2 K`` (ask for the
least certifiable k1 at k2 = K), ``--k1-max``/``--k2-max`` (the search box), ``--plot FILE``
(PNG and SVG) and ``--json``. Exit 0 when the region is non-empty, 2 when no gains exist
(the message names the face that excludes them) or on bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from typing import Any

from viscert.cli.exit_codes import ExitCode
from viscert.cli.option_types import number
from viscert.cli.scenario_options import add_scenario_options
from viscert.invariance.methods import MethodName


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "region",
        help="compute the certified (k1, k2) gain region",
        description="Compute a proved inner polygon of the safe gain set (every vertex "
        "certified; convexity covers the rest), k2_min, and with --k2 the least k1.",
    )
    # Vertices are certified by the interval method; --method is not offered.
    add_scenario_options(p, gains=False, method=False, footprint=True)
    add = p.add_argument
    add(
        "--k2",
        dest="k2_query",
        type=number("--k2"),
        help="report the least certified k1 at this k2",
    )
    add("--k1-max", type=number("--k1-max"), help="search box: largest k1 (default 20)")
    add("--k2-max", type=number("--k2-max"), help="search box: largest k2 (default 20)")
    add("--plot", metavar="FILE", help="draw the region into FILE.png and FILE.svg")
    add(
        "--method",
        dest="region_method",
        choices=(str(MethodName.INTERVAL), str(MethodName.SOS)),  # the sound certifiers
        default=str(MethodName.INTERVAL),
        help="certifier of the candidate gains: interval (default) or sos (the line-of-sight laws)",
    )
    p.set_defaults(run=run)


def scenario_from(args: argparse.Namespace, *, sampled_ok: bool = False) -> Any:
    """The scenario of the shared options (gains set to placeholders where absent).

    A non-zero time model is refused (exit 2) unless ``sampled_ok`` (``tune``)."""
    from viscert.cli.certify import build_scenario, continuous_only, settings

    scenario = build_scenario(settings(args))
    return scenario if sampled_ok else continuous_only(scenario, "this command")


def box_from(args: argparse.Namespace) -> tuple[float, float]:
    from viscert.gains.region import DEFAULT_K1_MAX, DEFAULT_K2_MAX
    from viscert.models.errors import ParameterError
    from viscert.models.parameters import MAX_GAIN_PER_S

    box = []
    for name, value, default in (
        ("k1_max", args.k1_max, DEFAULT_K1_MAX),
        ("k2_max", args.k2_max, DEFAULT_K2_MAX),
    ):
        value = default if value is None else value
        if not (math.isfinite(value) and 0.0 < value <= MAX_GAIN_PER_S):
            raise ParameterError(name, value, f"a finite number in (0, {MAX_GAIN_PER_S:g}]")
        box.append(float(value))
    return box[0], box[1]


def region_json(region: Any, scenario: Any) -> dict[str, Any]:
    """The ``--json`` form (deterministic; timings under ``timing``)."""
    from viscert.invariance.certificate import SCHEMA_VERSION, package_version, scenario_json

    out: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "k2_min": region.k2_min,
        "k2_min_lower": region.k2_min_lower,
        "vertices": [list(v) for v in region.vertices],
        "halfplanes": [list(h) for h in region.halfplanes],
        "box": list(region.box),
        "empty": region.empty,
        "empty_reason": region.empty_reason,
        "certified_points": [[p.k1, p.k2, p.margin] for p in region.points],
        "certifications": region.rounds,
        "cuts": region.cuts,
        "inputs": {k: v for k, v in scenario_json(scenario).items() if k not in ("k1", "k2")},
        "version": package_version(),
        "timing": {"seconds": region.seconds},
    }
    if region.k2_query is not None:
        out["k2"] = region.k2_query
        out["k1_min"] = region.k1_min
        out["k1_min_lower"] = region.k1_min_lower
    return out


def report(region: Any) -> str:
    lines = [
        f"certified region: {len(region.vertices)} vertices (every vertex certified; "
        "the polygon is inside the safe set by convexity)",
        f"k2_min:  {region.k2_min}  (no safe gains below k2 = {region.k2_min_lower})",
    ]
    if region.k2_query is not None:
        lines.append(
            f"k1_min at k2 = {region.k2_query:g}: {region.k1_min}  "
            f"(no safe gains below k1 = {region.k1_min_lower})"
        )
    lines.append("vertices (k1, k2), counter-clockwise:")
    lines += [f"  ({a:.6g}, {b:.6g})" for a, b in region.vertices]
    lines.append(f"{region.rounds} certifications, {region.cuts} cuts, {region.seconds:.1f} s")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from viscert.cli.certify import StderrProgress
    from viscert.cli.output_paths import check_plot_stem
    from viscert.gains.region import default_certifier, gain_region
    from viscert.invariance.certificate import finite_json
    from viscert.models.errors import ParameterError

    scenario = scenario_from(args, sampled_ok=True)
    k1_max, k2_max = box_from(args)
    if args.plot is not None:
        check_plot_stem("--plot", args.plot)
    if not scenario.time.continuous:
        return run_sampled(args, scenario, (k1_max, k2_max))
    if args.k2_query is not None and not (0.0 < args.k2_query <= k2_max):
        raise ParameterError("k2", args.k2_query, f"a number in (0, k2_max = {k2_max:g}]")
    progress = None if args.json else StderrProgress(sys.stderr)
    try:
        certifier = default_certifier
        if args.region_method == MethodName.SOS:
            from viscert.invariance.sos import certify_sos

            certifier = certify_sos
        region = gain_region(
            scenario,
            k1_max=k1_max,
            k2_max=k2_max,
            k2=args.k2_query,
            certifier=certifier,
            progress=None if progress is None else (lambda stage: progress(stage)),
        )
        if args.region_method == MethodName.SOS and args.k2_query is not None:
            from viscert.invariance.sos import least_k1_sos

            # One SDP gives a tighter least k1 than backing off a cut-optimal point.
            region = dataclasses.replace(region, k1_min=least_k1_sos(scenario, args.k2_query))
    finally:
        if progress is not None:
            progress.close()
    if region.empty:
        sys.stderr.write(
            f"viscert: error: gains: got none in the box k1 <= {k1_max:g}, k2 <= {k2_max:g},"
            f" expected certified gains ({region.empty_reason})\n"
        )
        return ExitCode.BAD_INPUT
    text = json.dumps(
        finite_json(region_json(region, scenario)), sort_keys=True, indent=2, allow_nan=False
    )
    if args.plot is not None:
        from pathlib import Path

        from viscert.report.atomic_files import build_files
        from viscert.report.region_figure import plot_region

        title = f"certified gains, law {scenario.law.kind.value}"
        build_files(Path(args.plot), lambda stem: plot_region(region, stem, title=title))
    sys.stdout.write((text if args.json else report(region)) + "\n")
    return ExitCode.OK


def sampled_points(result: Any) -> tuple[tuple[float, float, bool], ...]:
    """(k1, k2, certified) of a :class:`viscert.gains.sampled_region.SampledRegion`."""
    from viscert.invariance.certificate import Verdict

    return tuple((a, b, v is Verdict.CERTIFIED) for a, b, v, _ in result.points)


def sampled_title(scenario: Any) -> str:
    from viscert.models.parameters import DEG

    t = scenario.time
    return (
        f"law {scenario.law.kind.value}, T_S = {t.sample_period:g} s, TAU = {t.latency:g} s, "
        f"E_R = {t.range_noise:g} m, E_PHI = {t.bearing_noise / DEG:g} deg"
    )


def run_sampled(args: argparse.Namespace, scenario: Any, box: tuple[float, float]) -> int:
    """``region`` with a time model: the CT region, and sampled-data proofs on its grid.

    The sampled safe set is not convex (:mod:`viscert.gains.sampled_region`): no polygon is
    claimed for it, only the grid points each certified by its own proof. Exit 0 when at
    least one point is certified, 3 when none is, 2 when the CT region is already empty.
    ``--k2`` and ``--method sos`` are continuous-time questions: refused (exit 2).
    """
    from viscert.cli.certify import StderrProgress
    from viscert.gains.sampled_region import sampled_region
    from viscert.invariance.certificate import finite_json
    from viscert.models.errors import ParameterError

    if args.k2_query is not None:
        raise ParameterError("--k2", args.k2_query, "no --k2 with a time model (no convex region)")
    if args.region_method != MethodName.INTERVAL:
        raise ParameterError("--method", args.region_method, "interval with a time model")
    progress = None if args.json else StderrProgress(sys.stderr)
    try:
        result = sampled_region(
            scenario,
            k1_max=box[0],
            k2_max=box[1],
            progress=None if progress is None else (lambda stage: progress(stage)),
        )
    finally:
        if progress is not None:
            progress.close()
    region = result.continuous
    if region.empty:
        sys.stderr.write(
            f"viscert: error: gains: got none in the box k1 <= {box[0]:g}, k2 <= {box[1]:g},"
            f" expected certified gains ({region.empty_reason}; continuous time already)\n"
        )
        return ExitCode.BAD_INPUT
    out = region_json(region, scenario)
    out["time_model"] = scenario.time.to_json()
    out["sampled_grid"] = result.grid
    out["sampled_points"] = [[a, b, v.value, m] for a, b, v, m in result.points]
    out["sampled_note"] = (
        "continuous-time region (time model dropped) and, at each grid point inside it, a "
        "sampled-data certificate: the sampled safe set is not convex, each point is a proof "
        "for that gain pair only"
    )
    text = json.dumps(finite_json(out), sort_keys=True, indent=2, allow_nan=False)
    if args.plot is not None:
        from pathlib import Path

        from viscert.report.atomic_files import build_files
        from viscert.report.region_figure import plot_region

        grid = sampled_points(result)
        title = sampled_title(scenario)
        build_files(Path(args.plot), lambda stem: plot_region(region, stem, title=title, grid=grid))
    certified = result.certified
    lines = [
        report(region),
        f"sampled-data proofs on a {result.grid} x {result.grid} grid inside the "
        f"continuous-time region: {len(certified)} of {len(result.points)} certified "
        "(points, not a region: the sampled safe set is not convex)",
        *(f"  certified ({a:.6g}, {b:.6g})" for a, b in certified),
    ]
    sys.stdout.write((text if args.json else "\n".join(lines)) + "\n")
    return ExitCode.OK if certified else ExitCode.UNKNOWN
