"""The one error type for invalid inputs."""

from __future__ import annotations


class ParameterError(ValueError):
    """A parameter or map entry is invalid; the message reads ``field: got X, expected Y``."""

    def __init__(self, field: str, got: object, expected: str) -> None:
        self.field = field
        self.got = got
        self.expected = expected
        super().__init__(f"{field}: got {got!r}, expected {expected}")
