"""Run a sweep on a Dask client: resume, submit, collect, write the table as it grows.

Every point is one task. A task whose worker dies is re-run by the scheduler elsewhere
(``allowed-failures``); a task that raises is retried ``retries`` times; a point that keeps
failing becomes an ``unknown`` row with the error. Rows are kept in the order of the points,
whatever order the tasks finish in, and the table is rewritten atomically every
``write_every`` seconds and at the end (also when the run is interrupted), so a resumed run
skips every point already in ``--out``. Rows with an error are computed again on resume.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from viscert.sweep.spec import Point, SweepSpec
from viscert.sweep.table import (
    PointKey,
    Row,
    failed_row,
    make_row,
    point_key,
    read_rows,
    write_table,
)

#: Re-runs of a task that raised, before its point is recorded as unknown.
RETRIES = 2
#: Least time between two rewrites of the table during a run [s].
WRITE_EVERY_S = 2.0

#: compute(question, values) -> the question's cells; runs on a worker.
Compute = Callable[[Any, tuple[tuple[str, object], ...]], Mapping[str, str]]
Progress = Callable[[int, int], None]


def answer_point(question: Any, values: tuple[tuple[str, object], ...]) -> dict[str, str]:
    """The question's cells at the point of ``values`` (the task each worker runs)."""
    from viscert.sweep.spec import scenario_of

    return question.answer(scenario_of(dict(values)))


@dataclass(frozen=True)
class SweepResult:
    """The rows in point order, and how many were computed now, taken from --out, failed."""

    rows: tuple[Row, ...]
    computed: int
    skipped: int
    failed: int


def _error_text(err: BaseException | None, status: str) -> str:
    """The row's error: the task's exception, or (none recorded: a task whose worker was lost
    with its result) the future's status."""
    if err is None:
        return f"Lost: the task ended {status} without a result or an error (its worker died)"
    first = str(err).strip().splitlines()[0] if str(err).strip() else ""
    return f"{type(err).__name__}: {first}" if first else type(err).__name__


def run_sweep(
    spec: SweepSpec,
    client: Any,
    *,
    out: Path | None = None,
    compute: Compute = answer_point,
    retries: int = RETRIES,
    progress: Progress | None = None,
    write_every: float = WRITE_EVERY_S,
) -> SweepResult:
    """Answer every point of ``spec`` not yet in ``out`` on ``client``; write ``out``."""
    done, todo = split(spec, read_rows(out, spec) if out is not None else {})
    skipped = len(done)
    total = spec.size

    def write() -> None:
        if out is not None:
            write_table(out, spec, [done[i] for i in sorted(done)])

    if not todo:  # nothing to compute: no client needed (it may be None)
        write()
        return SweepResult(tuple(done[i] for i in sorted(done)), 0, skipped, 0)
    from distributed import as_completed

    run = uuid.uuid4().hex[:12]  # task keys only: never in the table
    futures = {
        client.submit(
            compute,
            spec.question,
            point.values,
            key=f"viscert-sweep-{run}-{point.index}",
            retries=retries,
            pure=False,
        ): point
        for point in todo
    }
    failed = 0
    last = time.monotonic()
    if progress is not None:
        progress(len(done), total)
    try:
        for future in as_completed(futures):
            point = futures.pop(future)
            if future.status == "finished":
                row = _row(spec, point, future.result())
            else:
                row = failed_row(spec, point, _error_text(future.exception(), future.status))
            failed += bool(row["error"])
            done[point.index] = row
            if progress is not None:
                progress(len(done), total)
            if time.monotonic() - last >= write_every:
                write()
                last = time.monotonic()
    finally:
        client.cancel(list(futures))
        write()
    return SweepResult(tuple(done[i] for i in sorted(done)), len(todo), skipped, failed)


def split(spec: SweepSpec, known: Mapping[PointKey, Row]) -> tuple[dict[int, Row], list[Point]]:
    """The rows of ``known`` that answer a point (by index), and the points still to compute
    (missing from ``known``, or there with an error)."""
    done: dict[int, Row] = {}
    todo: list[Point] = []
    for point in spec.points():
        row = known.get(point_key(point))
        if row is not None and not row["error"]:
            done[point.index] = row
        else:
            todo.append(point)
    return done, todo


def _row(spec: SweepSpec, point: Point, cells: Any) -> Row:
    """The row of a task's result; a malformed result is a failed point, not a crash."""
    expected = set(spec.question.columns)
    if not isinstance(cells, Mapping) or set(cells) != expected:
        return failed_row(spec, point, f"the task returned {cells!r}, not the question's cells")
    return make_row(spec, point, cells)
