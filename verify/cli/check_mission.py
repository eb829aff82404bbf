"""``viscert check-mission``: certify *given* gains and corner radii for a corridor mission.

The counterpart of ``viscert tune --map`` for parameters chosen elsewhere: nothing is tuned;
the per-cell certificates, the turn intervals (a radius outside its interval refutes the
plan), the actuator limits over K, the proved follower offsets, the whole-mission tube check
and the replay are those of :func:`viscert.mission.tune.check_mission`. Same files, output and
exit status as ``tune --map`` (0 certified, 1 refuted, 3 unknown, 2 bad input).
"""

from __future__ import annotations

import argparse

from viscert.cli.option_types import number
from viscert.cli.scenario_options import add_time_options


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``check-mission``."""
    p = subparsers.add_parser(
        "check-mission",
        help="certify given gains and turning radii for a corridor mission (no tuning)",
        description="Certify the follower gains k1, k2 and one turning radius R_L per corner "
        "for a corridor map. Exit 0 certified, 1 refuted, 3 unknown, 2 bad input.",
    )
    add = p.add_argument
    add(
        "--map",
        nargs="?",
        const="",
        default="",
        metavar="FILE",
        help="TOML map (default: the built-in corridor)",
    )
    add(
        "--k1",
        type=number("--k1"),
        nargs="+",
        required=True,
        metavar="K1",
        help="speed gain k1 of (12a) [1/s]; for a convoy map one for every follower, or one per"
        " follower in order",
    )
    add(
        "--k2",
        type=number("--k2"),
        nargs="+",
        required=True,
        metavar="K2",
        help="heading gain k2 of (12b) [1/s]; one for every follower, or one per follower",
    )
    add(
        "--R-L",
        dest="R_L",
        type=number("--R-L"),
        nargs="*",
        default=[],
        metavar="R",
        help="the leader's turning radius [m] at each corner, in the order of the sequence",
    )
    add(
        "--follower-offset",
        type=number("--follower-offset"),
        help="a stated bound on F's lateral offset from L's line of travel at the exit face "
        "[m] (an assumption; default: the bound viscert proves)",
    )
    # the follower's time model (overrides the map's [follower] keys): sampled control
    add_time_options(p)
    add("--report", metavar="DIR", help="write a report with figures into DIR")
    add("--out", metavar="DIR", default=".", help="where certified_params.* go")
    add("--json", action="store_true", help="print the JSON result alone on stdout")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from viscert.cli.mission import run_check

    return run_check(args)
