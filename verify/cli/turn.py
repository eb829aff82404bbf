"""``viscert turn``: the safe interval of the leader's turning radius for one corner (19).

Exit 0 when a safe R_L exists, 1 when the transition is infeasible, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable

from viscert.cli.option_types import number
from viscert.models.parameters import MAX_LENGTH_M


def LENGTH(field: str) -> Callable[[str], float]:
    """A length option of a corner [m]: finite, in (0, MAX_LENGTH_M] (``--rd 1e308`` hung).

    Errors name the field of :class:`viscert.models.turning.TurnGeometry` (``r0``, ``rd``...),
    as its own checks do.
    """
    return number(field, low=0.0, high=MAX_LENGTH_M, unit="m")


EXIT_FEASIBLE = 0
EXIT_INFEASIBLE = 1

#: Keys of the result printed in the readable table, in order.
TABLE_KEYS: tuple[str, ...] = (
    "turn",
    "follower_offset",
    "feasible",
    "R_L_min",
    "R_L_max",
    "R_Fw",
    "min_bound_by",
    "max_bound_by",
    "R_Fw_paper",
    "R_L_min_paper",
    "R_L_max_paper",
    "feasible_offset",
)


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``turn`` with its options."""
    p = subparsers.add_parser(
        "turn",
        help="safe leader turning radius R_L for one corner (paper (18)-(19), corrected)",
        description="Safe interval of the leader's turning radius at a corner, for every "
        "follower position with |y_F| <= Y, beside the paper's (18)/(19).",
    )
    p.add_argument("--r0", type=LENGTH("r0"), required=True, help="robot radius r_0")
    p.add_argument("--rd", type=LENGTH("rd"), required=True, help="desired L-F distance r_d")
    p.add_argument("--width", type=LENGTH("width"), required=True, help="free width w_i of cell i")
    p.add_argument(
        "--next-width", type=LENGTH("next_width"), required=True, help="free width w_{i+1}"
    )
    p.add_argument(
        "--follower-offset",
        type=number("follower_offset", low=0.0, high=MAX_LENGTH_M, low_open=False, unit="m"),
        default=None,
        metavar="Y",
        help="largest |lateral offset| of F from L's line of travel at the exit "
        "face (default: anywhere in the cell, w_i/2)",
    )
    p.add_argument("--left", action="store_true", help="left turn (default: right)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def _clean(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def result_dict(args: argparse.Namespace) -> dict[str, object]:
    """Compute the interval and return the inputs and results as a flat, JSON-ready dict."""
    from viscert.models.turning import TurnGeometry, turn_interval

    geom = TurnGeometry(
        args.r0,
        args.rd,
        args.width,
        args.next_width,
        follower_offset=args.follower_offset,
        left=args.left,
    )
    res = turn_interval(geom)
    out: dict[str, object] = {
        "r0": geom.r0,
        "rd": geom.rd,
        "width": geom.width,
        "next_width": geom.next_width,
        "follower_offset": geom.offset,
        "follower_offset_given": args.follower_offset is not None,
        "turn": "left" if geom.left else "right",
    }
    for key in (
        "feasible",
        "R_L_min",
        "R_L_max",
        "R_Fw",
        "R_Fw_paper",
        "R_L_min_paper",
        "R_L_max_paper",
        "min_bound_by",
        "max_bound_by",
        "feasible_offset",
        "resolution",
    ):
        out[key] = _clean(getattr(res, key))
    return out


def run(args: argparse.Namespace) -> int:
    """Print the interval (table or JSON); 0 feasible, 1 infeasible (ParameterError: 2)."""
    out = result_dict(args)
    if args.json:
        print(json.dumps(out, sort_keys=True, allow_nan=False))
    else:
        for key in TABLE_KEYS:
            value = out[key]
            text = f"{value:.6g}" if isinstance(value, float) else str(value)
            print(f"{key:<16} {text}")
        if not out["feasible"]:
            hint = out["feasible_offset"]
            print(
                "infeasible: no safe R_L; "
                + (
                    f"feasible for --follower-offset <= {hint:.6g}"
                    if hint is not None
                    else "no follower offset bound makes it feasible"
                )
            )
    return EXIT_FEASIBLE if out["feasible"] else EXIT_INFEASIBLE
