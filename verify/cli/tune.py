"""``viscert tune``: the gains with the largest proved margin; with ``--map``, a whole mission.

Without ``--map``: the scenario options of ``viscert certify`` plus ``--u-fm``, ``--w-fm``
(follower actuator limits), ``--k1-max``, ``--k2-max``; prints k1, k2, margin, eps_r and the
certificate of the chosen gains. With ``--map [FILE]`` (default: the built-in corridor) it
certifies the mission cell by cell and writes ``certified_params.json`` and a ROS 2
parameter file (see :mod:`viscert.mission.tune`).
"""

from __future__ import annotations

import argparse

from viscert.cli.option_types import number
from viscert.cli.scenario_options import add_scenario_options


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "tune",
        help="choose certified gains (for one formation, or for a corridor mission with --map)",
        description="Choose the gains with the largest proved margin under actuator and "
        "ultimate-set limits, then re-certify them. Exit 0 certified, 3 not certified, "
        "2 bad input or no gains exist.",
    )
    # The gains are what tune chooses; re-certification always uses the interval method.
    add_scenario_options(p, gains=False, method=False, footprint=True)
    add = p.add_argument
    add("--u-fm", type=number("--u-fm"), help="follower speed limit |u_F| <= u_FM over K [m/s]")
    add(
        "--w-fm",
        type=number("--w-fm"),
        help="follower turn-rate limit |w_F| <= w_FM over K [rad/s]",
    )
    add("--k1-max", type=number("--k1-max"), help="search box: largest k1 (default 20)")
    add("--k2-max", type=number("--k2-max"), help="search box: largest k2 (default 20)")
    add(
        "--plot",
        metavar="FILE",
        help="draw the certified region, the chosen gains and the constraints into "
        "FILE.png and FILE.svg",
    )
    add(
        "--map",
        nargs="?",
        const="",
        metavar="FILE",
        help="certify a corridor mission (TOML map; no FILE: the built-in corridor)",
    )
    add("--report", metavar="DIR", help="with --map: write a report with figures into DIR")
    add(
        "--out",
        metavar="DIR",
        help="with --map: where certified_params.* go (default: the current directory)",
    )
    add(
        "--follower-offset",
        type=number("--follower-offset"),
        help="with --map: a stated bound on F's lateral offset from L's line of travel at "
        "the exit face [m] (an assumption; default: the bound viscert proves)",
    )
    p.set_defaults(run=run)


#: Options that apply only with --map, and only without it (a flag that does not apply to the
#: chosen mode is an error, not a silent no-op).
MAP_ONLY: dict[str, str] = {
    "follower_offset": "--follower-offset",
    "out": "--out",
    "report": "--report",
}
SCENARIO_ONLY: dict[str, tuple[str, str]] = {
    "plot": ("--plot", "no --map (with --map, --report DIR draws the figures)"),
    "config": ("--config", "no --map (the map holds the scenario; override its values by flags)"),
}


def check_mode(args: argparse.Namespace) -> None:
    """ParameterError for an option given that the chosen mode (with or without --map) ignores."""
    from viscert.models.errors import ParameterError

    if args.map is None:
        for dest, flag in MAP_ONLY.items():
            if getattr(args, dest) is not None:
                raise ParameterError(flag, getattr(args, dest), "to be used with --map")
    else:
        for dest, (flag, expected) in SCENARIO_ONLY.items():
            if getattr(args, dest) is not None:
                raise ParameterError(flag, getattr(args, dest), expected)


def run(args: argparse.Namespace) -> int:
    check_mode(args)
    if args.map is not None:
        from viscert.cli.mission import run_map

        return run_map(args)
    from viscert.cli.tune_scenario import run_scenario

    return run_scenario(args)
