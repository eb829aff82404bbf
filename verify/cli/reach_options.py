"""Parsing shared by ``viscert reach`` and ``viscert falsify``: states and atomic files."""

from __future__ import annotations

import math
import os
import tempfile

from viscert.models.errors import ParameterError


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


def positive(field: str, value: object, *, integer: bool = False) -> float:
    """A finite number > 0 (an integer >= 1 with ``integer``), else ParameterError."""
    kind = "an integer >= 1" if integer else "a finite number > 0"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(field, value, kind)
    if integer and not isinstance(value, int):
        raise ParameterError(field, value, kind)
    if not math.isfinite(value) or value <= 0:
        raise ParameterError(field, value, kind)
    return value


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
