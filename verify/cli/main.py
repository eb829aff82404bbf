"""The ``viscert`` command line: one subcommand per module in :mod:`viscert.cli`.

Each command module exposes ``add_parser(subparsers)`` and ``run(args) -> int``. Heavy
imports live inside ``run`` so that ``viscert --help`` stays instant.

Exit codes are shared by every command: 0 certified / success, 1 refuted, 2 bad input
(one line on stderr naming the bad field, no traceback), 3 unknown.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import re
import sys
import warnings
from collections.abc import Sequence
from typing import Any, NoReturn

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
    "viscert.cli.chain",
    "viscert.cli.sweep",
)


#: numpy's floating-point warnings at extreme valid values: noise for a CLI user (every check
#: fails closed on the NaN or inf they announce, so nothing is lost by not printing them).
NUMPY_NOISE = r"(overflow|invalid value|divide by zero|underflow) encountered"


def _is_number(text: str) -> bool:
    """True for ``-inf``, ``-nan``, ``-1e308`` and number lists such as a state ``-2,0,0``:
    argparse would take them for options."""
    try:
        for part in text.split(","):
            float(part)
    except ValueError:
        return False
    return True


def usage_message(message: str) -> str:
    """argparse's usage error as ``FIELD: got X, expected Y`` (the contract of every error)."""
    if match := re.fullmatch(r"argument (\S+): (\S+: got .*)", message, re.DOTALL):
        return match[2]  # one of our type functions: already in the form
    if match := re.fullmatch(r"argument (\S+): expected (.*) arguments?", message):
        values = "value" if match[2] == "one" else "values"
        return f"{match[1]}: got nothing, expected {match[2]} {values}"
    if match := re.fullmatch(r"argument (\S+): invalid choice: (.*) \(choose from (.*)\)", message):
        return f"{match[1]}: got {match[2]}, expected one of {match[3]}"
    if match := re.fullmatch(r"argument (\S+): ignored explicit argument (.*)", message):
        return f"{match[1]}: got {match[2]}, expected no value (a flag)"
    if match := re.fullmatch(r"argument (\S+): (.*)", message, re.DOTALL):
        return f"{match[1]}: got an invalid value ({match[2]}), expected a valid value (see --help)"
    if match := re.fullmatch(r"the following arguments are required: (.*)", message):
        first = match[1].split(",")[0].strip()
        return f"{first}: got nothing, expected a value (required: {match[1]})"
    if match := re.fullmatch(r"unrecognized arguments: (.*)", message, re.DOTALL):
        first = match[1].split()[0] if match[1].split() else "arguments"
        field = first if first.startswith("-") else "arguments"
        return f"{field}: got {match[1]!r}, expected only the options of the command (see --help)"
    return f"arguments: got {message!r}, expected valid options (see --help)"


class Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one ``FIELD: got X, expected Y`` line and exit
    code 2, never abbreviates a long option (``--alpha`` is not ``--alpha-deg``), and takes a
    number-like word (``-inf``, ``-1e308``) as a value, not an option."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs["allow_abbrev"] = False
        super().__init__(*args, **kwargs)

    def _parse_optional(self, arg_string: str) -> Any:
        if arg_string.startswith("-") and _is_number(arg_string):
            return None
        return super()._parse_optional(arg_string)

    def error(self, message: str) -> NoReturn:
        line = " ".join(usage_message(message).split())
        sys.stderr.write(f"viscert: error: {line}\n")
        raise SystemExit(ExitCode.BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="viscert",
        description="Certify that a follower robot keeps its leader in view.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse, run one command; the exit code of :class:`ExitCode`, whatever happens.

    Bad input (ParameterError) is one line and 2; an interrupt is 130 (the writers leave no
    half-written file); any other exception on input that passed validation is a crash, which
    is not a refutation: one line with its reason and UNKNOWN (3), never a traceback.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:  # a usage error (2, one line written) or --help (0)
        return int(done.code or 0) if isinstance(done.code, int) else ExitCode.BAD_INPUT
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=NUMPY_NOISE, category=RuntimeWarning)
            code = int(args.run(args))
            sys.stdout.flush()  # a closed pipe surfaces here, inside the handlers below
            return code
    except ParameterError as err:
        sys.stderr.write(f"viscert: error: {_one_line(str(err))}\n")
        return ExitCode.BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("viscert: interrupted\n")
        return ExitCode.INTERRUPTED
    except BrokenPipeError:  # the reader went away (``viscert ... | head``): nothing to say
        _silence_stdout()
        return ExitCode.BROKEN_PIPE
    except Exception as err:  # the contract: a crash is "unknown", not "refuted"
        reason = _one_line(f"{args.command} failed: {type(err).__name__}: {err}")
        if getattr(args, "json", False):
            sys.stdout.write(
                json.dumps({"verdict": "unknown", "reason": reason}, allow_nan=False) + "\n"
            )
        sys.stderr.write(f"viscert: unknown: {reason}\n")
        return ExitCode.UNKNOWN


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush cannot raise again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


def _one_line(text: str) -> str:
    return " ".join(text.split())


if __name__ == "__main__":
    raise SystemExit(main())
