"""Run a sweep on a Dask client: resume, submit, collect, write the table as it grows.

Points travel in chunks (:func:`chunks`): large ones first, so that the scheduler, the client
and the workers exchange a few messages instead of one round trip per point (on a 2-core
machine those processes share the cores with the workers), single points last, so that the
workers finish together. In a chunk every point is answered on its own: a point that raises
is retried ``retries`` times on the spot, then becomes an ``unknown`` row with the error; the
others are unaffected. A chunk whose worker dies is re-run by the scheduler elsewhere
(``allowed-failures``); a chunk that still fails (KilledWorker, or any error outside the
points' answers) is split into one task per point, each with ``retries``, so a point that
keeps killing its worker is isolated and recorded ``unknown`` with the error, and no point is
lost. Rows are kept in the order of the points, whatever order the tasks finish in, and the
table is rewritten atomically every ``write_every`` seconds and at the end (also when the run
is interrupted), so a resumed run skips every point already in ``--out``. Rows with an error
are computed again on resume. The rows never depend on the chunking: each is its point's
answer, computed alone.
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
#: Most points in one task: a worker lost with a chunk costs at most this many re-computed
#: points, and the progress bar moves at least every MAX_CHUNK points of a worker.
MAX_CHUNK = 16
#: A chunk takes 1 / (CHUNK_SPLIT * workers) of the points still unassigned (guided
#: self-scheduling), so each worker gets about CHUNK_SPLIT chunks per halving of the rest.
CHUNK_SPLIT = 2

#: compute(question, values) -> the question's cells; runs on a worker.
Compute = Callable[[Any, tuple[tuple[str, object], ...]], Mapping[str, str]]
Progress = Callable[[int, int], None]


def answer_point(question: Any, values: tuple[tuple[str, object], ...]) -> dict[str, str]:
    """The question's cells at the point of ``values`` (the task each worker runs)."""
    from viscert.sweep.spec import scenario_of

    return question.answer(scenario_of(dict(values)))


Values = tuple[tuple[str, object], ...]
#: A chunk's answer, point by point: (True, the cells) or (False, the error text).
Outcome = tuple[bool, Any]


def answer_chunk(
    compute: Compute, question: Any, chunk: tuple[Values, ...], retries: int
) -> list[Outcome]:
    """Every point of ``chunk`` answered on its own (the task each worker runs): a point that
    raises is tried ``retries`` more times, then recorded with its error."""
    outcomes: list[Outcome] = []
    for values in chunk:
        for attempt in range(retries + 1):
            try:
                outcomes.append((True, compute(question, values)))
                break
            except Exception as err:  # the point's own failure: recorded, the chunk goes on
                if attempt == retries:
                    outcomes.append((False, _error_text(err, "error")))
    return outcomes


def chunks(points: list[Point], workers: int) -> list[list[Point]]:
    """``points`` cut into tasks, in order: each takes ceil(rest / (CHUNK_SPLIT * workers))
    points, at most MAX_CHUNK, at least 1 (49 points on 2 workers: 13, 9, 7, 5, 4, 3, 2, 2,
    1, 1, 1, 1)."""
    out: list[list[Point]] = []
    start = 0
    while start < len(points):
        rest = len(points) - start
        size = max(1, min(MAX_CHUNK, -(-rest // (CHUNK_SPLIT * max(workers, 1)))))
        out.append(points[start : start + size])
        start += size
    return out


def _worker_count(client: Any) -> int:
    """The workers of ``client``'s cluster now (1 when it cannot say)."""
    try:
        return max(1, len(client.scheduler_info().get("workers", {})))
    except (AttributeError, OSError, TimeoutError):
        return 1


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

    def submit_chunk(chunk: list[Point]) -> Any:
        values = tuple(point.values for point in chunk)
        key = f"viscert-sweep-{run}-{chunk[0].index}-{len(chunk)}"
        return client.submit(
            answer_chunk, compute, spec.question, values, retries, key=key, pure=False
        )

    def submit_point(point: Point) -> Any:
        key = f"viscert-sweep-{run}-{point.index}"
        return client.submit(
            compute, spec.question, point.values, key=key, retries=retries, pure=False
        )

    #: future -> (its points, True for a chunk task, False for a single point's)
    futures: dict[Any, tuple[list[Point], bool]] = {
        submit_chunk(chunk): (chunk, True) for chunk in chunks(todo, _worker_count(client))
    }
    failed = 0
    last = time.monotonic()
    if progress is not None:
        progress(len(done), total)
    pending = as_completed(list(futures))
    try:
        for future in pending:
            points, is_chunk = futures.pop(future)
            if is_chunk:
                rows = _chunk_rows(spec, points, future)
                if rows is None:  # the chunk itself failed: one task per point, with retries
                    for point in points:
                        single = submit_point(point)
                        futures[single] = ([point], False)
                        pending.add(single)
                    continue
            elif future.status == "finished":
                rows = [_row(spec, points[0], future.result())]
            else:
                error = _error_text(future.exception(), future.status)
                rows = [failed_row(spec, points[0], error)]
            for point, row in zip(points, rows, strict=True):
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


def _chunk_rows(spec: SweepSpec, points: list[Point], future: Any) -> list[Row] | None:
    """The rows of a finished chunk task; None when the task failed or its result is not one
    outcome per point (then its points are run one by one)."""
    if future.status != "finished":
        return None
    outcomes = future.result()
    if not isinstance(outcomes, list) or len(outcomes) != len(points):
        return None
    rows = []
    for point, outcome in zip(points, outcomes, strict=True):
        if not (isinstance(outcome, tuple) and len(outcome) == 2):
            return None
        ok, payload = outcome
        rows.append(_row(spec, point, payload) if ok else failed_row(spec, point, str(payload)))
    return rows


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
