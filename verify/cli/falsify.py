"""``viscert falsify``: the worst leader from a start state, by optimal control (CasADi).

Same scenario flags as ``certify``, plus ``--from X,Y,BETA``, ``--horizon T`` and
``--intervals N``. The reported exit time and largest h come from the exact-law replay, never
from the smoothed solver model. Exit 1 when the replay leaves K, 3 when it does not (no proof
either way), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys

from viscert.cli.scenario_options import add_scenario_options


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "falsify",
        help="the worst leader manoeuvre from a start state (CasADi + exact replay)",
        description="Search leader inputs that drive F out of view (multiple shooting, "
        "IPOPT), then replay them with the exact law. Exit 1 left K, 3 not found, 2 bad input.",
    )
    add_scenario_options(p, method=False)
    p.add_argument("--from", dest="start", metavar="X,Y,BETA", help="start state (required)")
    p.add_argument("--horizon", type=float, help="horizon T [s] (default 3)")
    p.add_argument("--intervals", type=int, help="piecewise-constant intervals (default 20)")
    p.add_argument("--plot", metavar="FILE", help="draw the replayed path, input and h_k(t)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from viscert.cli.certify import build_scenario, continuous_only, settings
    from viscert.cli.reach_options import (
        MAX_HORIZON,
        MAX_INTERVALS,
        parse_state,
        positive,
        require_in_k,
    )
    from viscert.models.errors import ParameterError
    from viscert.reachability.falsify import DEFAULT_HORIZON, DEFAULT_INTERVALS, falsify

    scenario = continuous_only(build_scenario(settings(args)), "falsify")
    if args.start is None:
        raise ParameterError("from", None, "a start state X,Y,BETA")
    start = parse_state("from", args.start)
    require_in_k("from", start, scenario)
    horizon = positive(
        "horizon", DEFAULT_HORIZON if args.horizon is None else args.horizon, at_most=MAX_HORIZON
    )
    intervals = DEFAULT_INTERVALS if args.intervals is None else args.intervals
    positive("intervals", intervals, integer=True, at_most=MAX_INTERVALS)
    if args.plot is not None:
        from viscert.cli.reach_options import check_writable

        check_writable("plot", args.plot)
        if not args.plot.lower().endswith((".svg", ".png")):
            raise ParameterError("plot", args.plot, "a file name ending in .svg or .png")
    result = falsify(scenario, start, horizon=float(horizon), intervals=int(intervals))
    if args.plot is not None:
        from viscert.cli.reach_options import write_atomic
        from viscert.report.falsify_figure import falsify_figure

        fmt = "svg" if args.plot.lower().endswith(".svg") else "png"
        write_atomic("plot", args.plot, falsify_figure(result, fmt))
    out = {**result.to_json(), "timing": {"total": result.seconds}}
    if args.json:
        sys.stdout.write(json.dumps(out, sort_keys=True, allow_nan=False) + "\n")
    else:
        r = result.replay
        what = f"leaves K at t = {r.t_exit:.4g} s" if r.leaves_K else f"stays ({r.status})"
        sys.stdout.write(
            f"replay with the exact law: {what}; max h = {r.max_h:.4g}\n"
            f"solver: {result.solver_status}, predicted max h {result.predicted_h:.4g} "
            f"(smoothed model)\ntime: {result.seconds:.1f} s\n"
        )
    return 1 if result.replay.leaves_K else 3
