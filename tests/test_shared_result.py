"""tests/conftest.py's ``shared_result``: a value is computed once per run, and a failed
computation stores nothing (the next ask computes again and sees the same error)."""

from __future__ import annotations

import pytest


def test_a_shared_result_is_computed_once_and_equal_when_loaded(shared_result) -> None:
    calls: list[int] = []

    def compute() -> dict[str, list[float]]:
        calls.append(1)
        return {"k": [1.5, 2.0]}

    first = shared_result("test_shared_result: once", compute)
    second = shared_result("test_shared_result: once", compute)
    assert first == second == {"k": [1.5, 2.0]}
    assert len(calls) == 1
    assert shared_result("test_shared_result: another key", lambda: 7) == 7  # keys apart


def test_a_failed_computation_stores_nothing(shared_result) -> None:
    calls: list[int] = []

    def fail() -> int:
        calls.append(1)
        raise RuntimeError("no value")

    for _ in range(2):
        with pytest.raises(RuntimeError, match="no value"):
            shared_result("test_shared_result: failing", fail)
    assert len(calls) == 2
    assert shared_result("test_shared_result: failing", lambda: 3) == 3
