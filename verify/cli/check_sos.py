"""``viscert check-sos FILE``: re-verify an SOS certificate file exactly, without any solver.

Exit 0 when every condition is verified, 1 when a check fails, 2 when the file is unreadable
or malformed.
"""

from __future__ import annotations

import argparse
import sys

EXIT_VERIFIED = 0
EXIT_FAILED = 1
EXIT_BAD_FILE = 2


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``check-sos FILE``."""
    p = subparsers.add_parser(
        "check-sos",
        help="re-verify an SOS certificate file in exact rational arithmetic",
        description="Re-derive the polynomial set from the scenario stored in FILE and check "
        "every stored Putinar certificate exactly (identity and positive definiteness).",
    )
    p.add_argument("file", metavar="FILE", help="a viscert-sos/1 JSON certificate file")
    p.set_defaults(run=run)


def _read(path: str) -> str:
    """The file's text: readable, at most MAX_FILE_BYTES, UTF-8 (else ParameterError)."""
    from viscert.invariance.sos.certificate_file import MAX_FILE_BYTES
    from viscert.models.errors import ParameterError

    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
    except OSError as err:
        raise ParameterError("file", path, f"a readable file ({err.strerror})") from err
    if len(data) > MAX_FILE_BYTES:
        raise ParameterError("file", path, f"a file of at most {MAX_FILE_BYTES} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ParameterError("file", path, f"a UTF-8 JSON file ({err.reason})") from err


def run(args: argparse.Namespace) -> int:
    from viscert.invariance.sos.certificate_file import verify_text
    from viscert.models.errors import ParameterError

    try:
        text = _read(args.file)
        ok, messages = verify_text(text)
    except ParameterError as err:
        sys.stderr.write(f"viscert: error: {' '.join(str(err).split())}\n")
        return EXIT_BAD_FILE
    for line in messages:
        print(line)
    print("verified" if ok else "check failed")
    return EXIT_VERIFIED if ok else EXIT_FAILED
