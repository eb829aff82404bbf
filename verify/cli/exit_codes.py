"""The exit codes of every ``viscert`` command, in one place.

A script must be able to tell a refutation from a crash: 1 means refuted and nothing else. A
crash on valid input is ``UNKNOWN`` (3) with its reason, bad input is ``BAD_INPUT`` (2), and an
interrupt is ``INTERRUPTED`` (130, the shell's 128 + SIGINT), and a reader that closes the
pipe early gets ``BROKEN_PIPE`` (141, 128 + SIGPIPE) without a traceback.
"""

from __future__ import annotations

import enum

from viscert.invariance.certificate import Verdict


class ExitCode(enum.IntEnum):
    """What a ``viscert`` process tells its caller."""

    OK = 0
    REFUTED = 1
    BAD_INPUT = 2
    UNKNOWN = 3
    INTERRUPTED = 130
    #: stdout was closed by its reader (128 + SIGPIPE, as a shell reports it).
    BROKEN_PIPE = 141


#: The exit code of each verdict (``CERTIFIED`` is ``OK``).
_OF_VERDICT = {
    Verdict.CERTIFIED: ExitCode.OK,
    Verdict.REFUTED: ExitCode.REFUTED,
    Verdict.UNKNOWN: ExitCode.UNKNOWN,
}


def exit_code(verdict: Verdict) -> ExitCode:
    """The exit code of a verdict."""
    return _OF_VERDICT[verdict]
