"""``viscert reach``: inner (proved) and outer (witnessed) estimates of the invariance kernel.

Same scenario flags as ``certify``. JSON keys: ``inner_fraction`` (sound lower bound),
``outer_fraction`` (seeded Monte Carlo estimate of the fraction with a replayed witness),
``gap``, ``boxes`` (the inner boxes, polar), ``verdict`` (invariant / partial / empty),
``members``, ``outer``, ``query`` (with --query) and ``timing``. Exit 0 on success, 2 on bad
input; a --query answer ``outside`` exits 1, ``unknown`` 3.

Tube mode (``--horizon T --from X,Y,BETA [--from-radius d]``, or ``--from FILE`` with a JSON
box file, see :mod:`viscert.cli.reach_start`): JSON ``verdict`` (kept / lost / unknown),
``proved_until``, ``witness`` (and ``start_boxes`` for a file); exit 0 kept, 1 lost, 3 unknown.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

from viscert.cli.scenario_options import add_scenario_options


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "reach",
        help="inner and outer estimates of the invariance kernel of K",
        description="Sound inner estimate (certified-invariant subsets of K) and witnessed "
        "outer estimate (states a replayed leader manoeuvre drives out) of the invariance "
        "kernel. Exit 0 done, 1 --query outside, 3 --query unknown, 2 bad input.",
    )
    add_scenario_options(p, method=False)
    p.add_argument("--query", metavar="X,Y,BETA", help="answer inside/outside/unknown for a state")
    p.add_argument("--boxes", metavar="FILE", help="write the inner boxes as JSON (atomic)")
    p.add_argument("--samples", type=int, help="Monte Carlo samples of the outer estimate")
    p.add_argument("--seed", type=int, help="seed of the Monte Carlo sample (default 0)")
    p.add_argument("--plot", metavar="FILE", help="draw x-y slices at several beta (.svg/.png)")
    p.add_argument("--horizon", type=float, help="tube mode: prove K kept on [0, T] from --from")
    p.add_argument(
        "--from",
        dest="start",
        metavar="X,Y,BETA|FILE",
        help="tube mode: start state, or a JSON box file (a --boxes output, a polar box, or "
        '{"lower": [x, y, beta], "upper": [...]})',
    )
    p.add_argument("--from-radius", type=float, help="tube mode: half width d of the start box")
    p.set_defaults(run=run)


def _options(args: argparse.Namespace) -> dict[str, Any]:
    from viscert.cli.reach_options import MAX_SAMPLES, check_writable, parse_state, positive
    from viscert.reachability.kernel import OUTER_SAMPLES, OUTER_SEED

    out: dict[str, Any] = {
        "query": None if args.query is None else parse_state("query", args.query),
        "samples": OUTER_SAMPLES if args.samples is None else args.samples,
        "seed": OUTER_SEED if args.seed is None else args.seed,
    }
    positive("samples", out["samples"], integer=True, at_most=MAX_SAMPLES)
    if isinstance(out["seed"], bool) or not isinstance(out["seed"], int) or out["seed"] < 0:
        from viscert.models.errors import ParameterError

        raise ParameterError("seed", out["seed"], "an integer >= 0")
    if args.boxes is not None:
        check_writable("boxes", args.boxes)
    if args.plot is not None:
        check_writable("plot", args.plot)
        if not args.plot.lower().endswith((".svg", ".png")):
            from viscert.models.errors import ParameterError

            raise ParameterError("plot", args.plot, "a file name ending in .svg or .png")
    return out


def _tube_options(args: argparse.Namespace) -> tuple[tuple[float, float, float], float, float]:
    from viscert.cli.reach_options import MAX_HORIZON, parse_state, positive
    from viscert.models.errors import ParameterError

    horizon = float(positive("horizon", args.horizon, at_most=MAX_HORIZON))
    if args.start is None:
        raise ParameterError("from", None, "a start state X,Y,BETA with --horizon")
    centre = parse_state("from", args.start)
    radius = 0.0 if args.from_radius is None else args.from_radius
    if isinstance(radius, bool) or not math.isfinite(radius) or radius < 0:
        raise ParameterError("from_radius", radius, "a finite number >= 0")
    return centre, float(radius), horizon


def run_tube(args: argparse.Namespace, scenario: Any) -> int:
    """``--horizon T --from X,Y,BETA [--from-radius d]``: the finite-horizon tube."""
    from viscert.cli.reach_options import require_in_k
    from viscert.cli.reach_start import is_box_file
    from viscert.reachability.tube import tube

    if args.start is not None and is_box_file(args.start):
        result = _file_tube(args, scenario)
        horizon = result.horizon
    else:
        centre, radius, horizon = _tube_options(args)
        require_in_k("from", centre, scenario)
        result = tube(scenario, centre, radius, horizon)
    out = result.to_json()
    if args.json:
        sys.stdout.write(json.dumps(out, sort_keys=True, allow_nan=False) + "\n")
    else:
        sys.stdout.write(
            f"verdict:      {result.verdict}\nproved until: {result.proved_until:.4g} s of "
            f"{horizon:g} s\nreason:       {result.reason}\n"
        )
    return {"kept": 0, "lost": 1, "unknown": 3}[result.verdict]


def _file_tube(args: argparse.Namespace, scenario: Any) -> Any:
    """``--from FILE``: the tube from every box of a JSON box file (viscert.cli.reach_start)."""
    from viscert.cli.reach_options import MAX_HORIZON, positive
    from viscert.cli.reach_start import read_start_boxes
    from viscert.models.errors import ParameterError
    from viscert.reachability.tube import boxes_tube

    horizon = float(positive("horizon", args.horizon, at_most=MAX_HORIZON))
    if args.from_radius is not None:
        raise ParameterError("from_radius", args.from_radius, "no --from-radius with a box file")
    return boxes_tube(scenario, read_start_boxes(args.start), horizon)


def query(scenario: Any, inner: Any, state: tuple[float, float, float]) -> dict[str, Any]:
    """``inside`` (in a certified member), ``outside`` (replayed witness) or ``unknown``."""
    import numpy as np
    from viscert.models.numeric import cartesian_to_polar
    from viscert.reachability.falsify import falsify
    from viscert.reachability.kernel import find_witness

    rho, _, phi = (float(v) for v in cartesian_to_polar()(*state))
    if inner.contains(rho, phi):
        return {"state": list(state), "answer": "inside", "witness": None}
    found = find_witness(scenario, np.array([state]))[0]
    if found is not None:
        return {"state": list(state), "answer": "outside", "witness": found.to_json()}
    worst = falsify(scenario, state)
    if worst.replay.leaves_K:
        return {"state": list(state), "answer": "outside", "witness": worst.to_json()}
    return {
        "state": list(state),
        "answer": "unknown",
        "witness": None,
        "falsifier": {"max_h": worst.replay.max_h, "status": worst.replay.status},
    }


def run(args: argparse.Namespace) -> int:
    from viscert.cli.certify import build_scenario, continuous_only, settings
    from viscert.cli.reach_options import write_atomic
    from viscert.reachability.kernel import (
        inner_estimate,
        outer_estimate,
        reach_verdict,
        with_members_json,
    )

    values = settings(args)
    scenario = continuous_only(build_scenario(values), "reach")
    if args.horizon is not None or args.start is not None or args.from_radius is not None:
        if args.horizon is None:
            from viscert.models.errors import ParameterError

            raise ParameterError("horizon", None, "a horizon T > 0 with --from")
        return run_tube(args, scenario)
    options = _options(args)
    if options["query"] is not None:
        from viscert.cli.reach_options import require_in_k

        require_in_k("query", options["query"], scenario)
    start = time.perf_counter()
    inner = inner_estimate(scenario)
    outer = outer_estimate(scenario, inner, samples=options["samples"], seed=options["seed"])
    result: dict[str, Any] = {
        "verdict": reach_verdict(inner),
        "inner_fraction": inner.fraction,
        "outer_fraction": outer.fraction,
        "gap": max(0.0, 1.0 - inner.fraction - outer.fraction),
        "boxes": [b.to_json() for b in inner.boxes],
        "members": with_members_json(inner),
        "inner_method": "union of family members certified invariant (interval B&B + arb); "
        "volume: sound lower bound from inner boxes",
        "outer": {
            "method": "seeded Monte Carlo, uniform in K; a sample counts when a screened "
            "leader signal drives it out and the exact-law DOP853 replay confirms it",
            "samples": outer.samples,
            "seed": outer.seed,
            "in_inner": outer.inside,
            "witnessed": outer.outside,
            "interval_95": list(outer.interval),
            "witness_example": outer.witnesses[0].to_json() if outer.witnesses else None,
        },
    }
    code = 0
    if options["query"] is not None:
        result["query"] = query(scenario, inner, options["query"])
        code = {"inside": 0, "outside": 1, "unknown": 3}[result["query"]["answer"]]
    result["timing"] = {
        "inner": inner.seconds,
        "outer": outer.seconds,
        "total": time.perf_counter() - start,
    }
    if args.boxes is not None:
        payload = {
            "coordinates": "polar (rho, phi, theta); x = rho cos theta, "
            "y = rho sin theta, beta = theta + pi - phi",
            "boxes": result["boxes"],
            "members": result["members"],
        }
        write_atomic("boxes", args.boxes, (json.dumps(payload, indent=1) + "\n").encode())
    if args.plot is not None:
        from viscert.report.kernel_figure import kernel_figure

        fmt = "svg" if args.plot.lower().endswith(".svg") else "png"
        write_atomic("plot", args.plot, kernel_figure(scenario, inner, fmt))
    if args.json:
        sys.stdout.write(json.dumps(result, sort_keys=True, allow_nan=False) + "\n")
    else:
        sys.stdout.write(_report(result) + "\n")
    return code


def _report(result: dict[str, Any]) -> str:
    outer = result["outer"]
    lines = [
        f"verdict:        {result['verdict']}",
        f"inner fraction: {result['inner_fraction']:.4%}  (proved, {len(result['members'])} "
        f"certified members, {len(result['boxes'])} boxes)",
        f"outer fraction: {result['outer_fraction']:.4%}  (Monte Carlo, {outer['witnessed']}"
        f"/{outer['samples']} samples witnessed, seed {outer['seed']}, 95% interval "
        f"[{outer['interval_95'][0]:.3%}, {outer['interval_95'][1]:.3%}])",
        f"gap:            {result['gap']:.4%}",
    ]
    if "query" in result:
        lines.append(f"query {result['query']['state']}: {result['query']['answer']}")
    timing = result["timing"]
    lines.append(f"time:           {timing['total']:.1f} s (inner {timing['inner']:.1f} s)")
    return "\n".join(lines)
