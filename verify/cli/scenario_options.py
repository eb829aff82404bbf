"""The scenario options shared by ``certify``, ``region`` and ``tune``.

All default to None so that :func:`viscert.cli.certify.settings` can layer defaults,
then a ``--config`` TOML file, then the flags.
"""

from __future__ import annotations

import argparse


def add_scenario_options(
    p: argparse.ArgumentParser, *, gains: bool = True, method: bool = True
) -> None:
    """Add the sensor, formation, leader and law options (and the gains, the method) to ``p``."""
    add = p.add_argument
    add("--alpha-deg", type=float, help="half angle of view alpha [deg] (default 30)")
    add("--range", type=float, help="sensor range L_s [m] (default 4)")
    add("--rd", type=float, help="desired distance r_d [m] (default 1.5)")
    add("--r0", type=float, help="robot radius r_0 [m] (default 0.2)")
    add("--u-lm", type=float, help="leader speed bound u_LM [m/s] (default 0.5)")
    add("--w-lm", type=float, help="leader turn-rate bound w_LM [rad/s] (default 0.3)")
    add("--forward-only", action="store_const", const=True, help="0 <= u_L <= u_LM")
    if gains:
        add("--k1", type=float, help="speed gain k1 (default 2)")
        add("--k2", type=float, help="heading gain k2 (default 1)")
    add("--law", help="follower law: los, fixed or los-measured (default los)")
    add(
        "--gamma-deg",
        type=float,
        help="fixed law: direction of the desired position from "
        "straight behind L [deg] (default 0)",
    )
    add("--no-collision", action="store_const", const=True, help="drop h3 = 2 r_0 - r <= 0")
    if method:
        add("--method", help="auto, sampling or interval (default auto)")
        add("--grid", type=int, help="sampling points per face coordinate (default 512)")
        add("--max-boxes", type=int, help="interval boxes per face (default 200000)")
    add("--config", metavar="FILE.toml", help="read the same keys from a TOML file")
    add("--json", action="store_true", help="print the JSON result alone on stdout")
