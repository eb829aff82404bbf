"""argparse ``type=`` functions whose errors read ``FIELD: got X, expected Y``.

argparse's own messages ("invalid float value", "expected one argument") do not name what was
expected; each function here raises :class:`argparse.ArgumentTypeError` with the contract's text,
which :class:`viscert.cli.main.Parser` prints as it is. The range of a scenario option is checked
later, where the ``--config`` file and the flags meet (:func:`viscert.cli.certify.checked`), so
that both are held to the same table; the functions here check only what the text can say.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def _fail(flag: str, text: str, expected: str) -> argparse.ArgumentTypeError:
    return argparse.ArgumentTypeError(f"{flag}: got {text!r}, expected {expected}")


def number(
    flag: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = True,
    unit: str = "",
) -> Callable[[str], float]:
    """A float option: any real number (``nan``/``inf`` left to the range check) if no range is
    given, else a finite one in ``(low, high]`` (``[low, high]`` when not ``low_open``)."""
    ranged = low is not None or high is not None
    if ranged:
        left = "(" if low_open else "["
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        expected = f"a finite number in {left}{lo}, {hi}]" + (f" {unit}" if unit else "")
    else:
        expected = "a number"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise _fail(flag, text, expected) from None
        if not ranged:
            return value
        ok = math.isfinite(value)
        ok = ok and (low is None or value > low or (not low_open and value == low))
        ok = ok and (high is None or value <= high)
        if not ok:
            raise _fail(flag, text, expected)
        return value

    parse.__name__ = "number"  # argparse names the type in some messages
    return parse


def integer(flag: str) -> Callable[[str], int]:
    """An integer option, written in decimal digits (its range is checked by the command)."""

    def parse(text: str) -> int:
        stripped = text.strip().lstrip("+-")
        # int() of a string of > 4300 digits raises ValueError; so does "1e9" or "2.5".
        if not stripped.isdigit() or len(stripped) > MAX_INT_DIGITS:
            raise _fail(flag, text, f"an integer of at most {MAX_INT_DIGITS} digits")
        return int(text)

    parse.__name__ = "integer"
    return parse


#: Most digits an integer option may have: no budget needs more, and int() stays cheap.
MAX_INT_DIGITS = 18
