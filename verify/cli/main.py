"""The ``viscert`` command line: one subcommand per module in :mod:`viscert.cli`.

Each command module exposes ``add_parser(subparsers)`` and ``run(args) -> int``. Heavy
imports live inside ``run`` so that ``viscert --help`` stays instant.

Exit codes are shared by every command: 0 certified / success, 1 refuted, 2 bad input
(one line on stderr naming the bad field, no traceback), 3 unknown.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from viscert.cli.exit_codes import ExitCode
from viscert.models.errors import ParameterError

#: Registered subcommands, in the order ``viscert --help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "viscert.cli.certify",
    "viscert.cli.region",
    "viscert.cli.tune",
    "viscert.cli.turn",
    "viscert.cli.check_sos",
    "viscert.cli.check_mission",
    "viscert.cli.reach",
    "viscert.cli.falsify",
)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"viscert: error: {message}\n")
        raise SystemExit(ExitCode.BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="viscert",
        description="Certify that a follower robot keeps its leader in view.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args))
    except ParameterError as err:
        sys.stderr.write(f"viscert: error: {err}\n")
        return ExitCode.BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
