"""The scenario options shared by ``certify``, ``region`` and ``tune``, from the field table.

Every option of :data:`viscert.models.parameters.SCENARIO_FIELDS` becomes a flag; all default
to None so that :func:`viscert.cli.certify.settings` can layer defaults, then a ``--config``
TOML file, then the flags (and ``tune --map`` can tell a given flag from an absent one).
"""

from __future__ import annotations

import argparse

from viscert.cli.option_types import integer, number
from viscert.models.parameters import SCENARIO_FIELDS, ScenarioField

#: The fields that are the gains (left out where the command chooses them).
GAIN_FIELDS = ("k1", "k2")


def _help(f: ScenarioField) -> str:
    """The field's help with its unit and default (the ``--no-collision`` kind has neither)."""
    if f.kind is bool:
        return f.help
    if f.kind is str:
        return f"{f.help}: {', '.join(f.choices)} (default {f.default})"
    unit = f" [{f.unit}]" if f.unit else ""
    return f"{f.help}{unit} (default {f.default:g})"


def add_scenario_options(
    p: argparse.ArgumentParser, *, gains: bool = True, method: bool = True, footprint: bool = False
) -> None:
    """Add the sensor, formation, leader and law options (and the gains, the method, and
    ``--footprint`` for the commands that prove a footprint's K) to ``p``."""
    add = p.add_argument
    for f in SCENARIO_FIELDS:
        if f.name in GAIN_FIELDS and not gains:
            continue
        if f.kind is bool:
            add(f.flag, dest=f.key, action="store_const", const=True, help=_help(f))
        elif f.kind is str:
            add(f.flag, dest=f.key, help=_help(f))
        else:
            add(f.flag, dest=f.key, type=number(f.flag), help=_help(f))
    if method:
        add("--method", help="auto, sampling, interval or sos (default auto)")
        add(
            "--grid",
            type=integer("--grid"),
            help="sampling points per face coordinate (default 512)",
        )
        add(
            "--max-boxes",
            type=integer("--max-boxes"),
            help="interval boxes per face (default 200000)",
        )
    if footprint:
        add(
            "--footprint",
            metavar="FILE.toml",
            help="a convex camera footprint in place of the triangle (alpha, L_s): a TOML file "
            "with vertices = [[x, y], ...] in F's camera frame (x forward) [m], counter-clockwise",
        )
    add("--config", metavar="FILE.toml", help="read the same keys from a TOML file")
    add("--json", action="store_true", help="print the JSON result alone on stdout")


def add_time_options(p: argparse.ArgumentParser) -> None:
    """Add the time-model options alone (``--sample-period``, ``--latency``, the noises)."""
    from viscert.models.parameters import FIELDS, TIME_FIELDS

    for name in TIME_FIELDS:
        f = FIELDS[name]
        p.add_argument(f.flag, dest=f.key, type=number(f.flag), help=_help(f))
