"""Parsing shared by ``viscert reach`` and ``viscert falsify``: states and atomic files."""

from __future__ import annotations

import math
import os
import tempfile
from typing import Any

from viscert.models.errors import ParameterError

#: Largest horizon [s] of a tube or a falsifier run (each step of either costs work).
MAX_HORIZON = 3600.0
#: Most piecewise-constant leader intervals of the falsifier (IPOPT's problem grows with them).
MAX_INTERVALS = 1000
#: Most Monte Carlo samples of the outer estimate.
MAX_SAMPLES = 100_000


def parse_state(field: str, text: object) -> tuple[float, float, float]:
    """``X,Y,BETA`` -> three finite floats; ParameterError naming ``field`` otherwise."""
    expected = "three finite numbers X,Y,BETA"
    if not isinstance(text, str):
        raise ParameterError(field, text, expected)
    parts = text.split(",")
    if len(parts) != 3:
        raise ParameterError(field, text, expected)
    try:
        values = tuple(float(p) for p in parts)
    except ValueError as err:
        raise ParameterError(field, text, expected) from err
    if not all(math.isfinite(v) for v in values):
        raise ParameterError(field, text, expected)
    return values  # type: ignore[return-value]


def positive(
    field: str, value: object, *, integer: bool = False, at_most: float = math.inf
) -> float:
    """A finite number in (0, at_most] (an integer >= 1 with ``integer``), else ParameterError."""
    kind = "an integer >= 1" if integer else "a finite number > 0"
    if at_most < math.inf:
        kind += f" and <= {at_most:g}"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(field, value, kind)
    if integer and not isinstance(value, int):
        raise ParameterError(field, value, kind)
    if not math.isfinite(value) or value <= 0 or value > at_most:
        raise ParameterError(field, value, kind)
    return value


def require_in_k(field: str, state: tuple[float, float, float], scenario: Any) -> None:
    """ParameterError unless ``state`` lies in K (h1, h2 and, with the collision face, h3 <= 0):
    the kernel, the tubes and the falsifier are about states of K. NaN fails closed."""
    from viscert.models.numeric import constraint_values, scenario_vector

    h = [float(v) for v in constraint_values()(*state, *scenario_vector(scenario))]
    active = h if scenario.include_collision else h[:2]
    if not all(v <= 0.0 for v in active):
        raise ParameterError(field, ",".join(repr(v) for v in state), "a state in K (h_k <= 0)")


def check_writable(field: str, path: str) -> None:
    """ParameterError unless ``path``'s folder exists and is writable (checked before work)."""
    folder = os.path.dirname(os.path.abspath(path)) or "."
    if not os.path.isdir(folder) or not os.access(folder, os.W_OK) or os.path.isdir(path):
        raise ParameterError(field, path, "a writable file path")


def write_atomic(field: str, path: str, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it over ``path``."""
    folder = os.path.dirname(os.path.abspath(path)) or "."
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".viscert-", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as handle:
                handle.write(data)
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
    except OSError as err:
        raise ParameterError(field, path, f"a writable file path ({err.strerror})") from err
