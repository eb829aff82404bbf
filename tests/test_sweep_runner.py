"""The sweep runner on an in-process Dask cluster: rows in point order whatever order the
tasks end in, a point that keeps failing is ``unknown`` with its error (after the retries),
and a resumed run computes only the points missing from ``--out`` (or failed there)."""

from __future__ import annotations

import csv
import io
import os
import time
import tomllib
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import pytest
from viscert.sweep.runner import MAX_CHUNK, answer_chunk, chunks, run_sweep
from viscert.sweep.spec import parse_spec
from viscert.sweep.table import csv_text

SPEC = """
[axes]
k1 = [1.0, 2.0, 3.0]
k2 = [1.0, 2.0]
"""


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=False,
            dashboard_address=None,  # type: ignore[arg-type]
        ) as cluster,
        Client(cluster) as c,
    ):
        yield c


def fake(
    log: Path, *, fail_k1: float | None = None, slow_k1: float | None = None
) -> Callable[..., Mapping[str, str]]:
    """A stand-in question: its cells from the point's values; appends each call to ``log``."""

    def compute(question: Any, values: tuple[tuple[str, object], ...]) -> dict[str, str]:
        v = dict(values)
        with log.open("a", encoding="utf-8") as handle:
            handle.write(f"{v['k1']},{v['k2']}\n")
        if v["k1"] == slow_k1:
            time.sleep(0.3)  # finishes after the later points
        if v["k1"] == fail_k1:
            raise ValueError(f"boom at k1 = {v['k1']}")
        margin = repr(float(v["k1"]) - 2.0 * float(v["k2"]))  # type: ignore[arg-type]
        return {"verdict": "certified", "margin": margin, "method": "fake", "digest": "d"}

    return compute


def calls(log: Path) -> list[str]:
    return log.read_text(encoding="utf-8").splitlines() if log.exists() else []


def test_rows_follow_the_points_and_a_failing_point_is_unknown_after_retries(
    client: Any, tmp_path: Path
) -> None:
    spec = parse_spec(tomllib.loads(SPEC))
    log, out = tmp_path / "calls.txt", tmp_path / "t.csv"
    result = run_sweep(
        spec, client, out=out, compute=fake(log, fail_k1=2.0, slow_k1=1.0), retries=2
    )
    rows = list(csv.DictReader(io.StringIO(out.read_text(encoding="utf-8"))))
    assert [(r["k1"], r["k2"]) for r in rows] == [
        (a, b) for a in ("1.0", "2.0", "3.0") for b in ("1.0", "2.0")
    ]
    assert out.read_text(encoding="utf-8") == csv_text(spec, result.rows)
    failed = [r for r in rows if r["k1"] == "2.0"]
    assert result.failed == 2 and all(r["verdict"] == "unknown" for r in failed)
    assert all(r["error"] == "ValueError: boom at k1 = 2.0" for r in failed)
    assert all(r["margin"] == "" for r in failed)
    assert calls(log).count("2.0,1.0") == 3  # the first run and two retries
    good = [r for r in rows if r["k1"] != "2.0"]
    assert all(r["verdict"] == "certified" and r["error"] == "" for r in good)


def test_a_resumed_run_computes_only_what_is_missing_or_failed(client: Any, tmp_path: Path) -> None:
    spec = parse_spec(tomllib.loads(SPEC))
    first_log, out = tmp_path / "first.txt", tmp_path / "t.csv"
    complete = run_sweep(spec, client, out=out, compute=fake(first_log))
    assert complete.computed == 6 and len(calls(first_log)) == 6
    full = out.read_text(encoding="utf-8")
    rows = [r for r in csv.DictReader(io.StringIO(full)) if (r["k1"], r["k2"]) != ("3.0", "1.0")]
    for row in rows:  # drop the point (3, 1), fail (1, 2): only those two are computed again
        if (row["k1"], row["k2"]) == ("1.0", "2.0"):
            row.update(verdict="unknown", margin="", error="KilledWorker: the worker died")
    out.write_text(csv_text(spec, rows), encoding="utf-8")
    log = tmp_path / "second.txt"
    result = run_sweep(spec, client, out=out, compute=fake(log))
    assert sorted(calls(log)) == ["1.0,2.0", "3.0,1.0"]
    assert (result.computed, result.skipped, result.failed) == (2, 4, 0)
    assert out.read_text(encoding="utf-8") == full
    again = run_sweep(spec, client, out=out, compute=fake(tmp_path / "third.txt"))
    assert (again.computed, again.skipped) == (0, 6) and not calls(tmp_path / "third.txt")


def die_at_k1_2(question: Any, values: tuple[tuple[str, object], ...]) -> dict[str, str]:
    """A stand-in question that kills its worker process at k1 = 2."""
    v = dict(values)
    if v["k1"] == 2.0:
        os._exit(1)
    return {"verdict": "certified", "margin": repr(-float(v["k1"])), "method": "f", "digest": "d"}  # type: ignore[arg-type]


def test_a_point_that_keeps_killing_its_worker_is_unknown_with_the_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The embedded cluster (worker processes under a nanny that restarts them): with no
    worker death allowed per task, the point fails with KilledWorker, and is recorded."""
    import viscert.sweep.cluster as cluster

    monkeypatch.setattr(cluster, "ALLOWED_FAILURES", 0)
    spec = parse_spec(tomllib.loads("[axes]\nk1 = [1.0, 2.0, 3.0]\n"))
    with cluster.sweep_client(None, 1) as client:
        result = run_sweep(spec, client, compute=die_at_k1_2)
    rows = {r["k1"]: r for r in result.rows}
    assert list(rows) == ["1.0", "2.0", "3.0"]  # no point dropped, in point order
    assert rows["2.0"]["verdict"] == "unknown"
    assert rows["2.0"]["error"].startswith("KilledWorker: ")
    # a point that was on the worker when it died may share the fate (no death is allowed
    # here): its task fails too (KilledWorker) or its result is lost with the worker (Lost);
    # it is then unknown with that error, never missing, never a wrong answer
    for row in result.rows:
        assert (row["verdict"], row["error"].split(":")[0]) in {
            ("certified", ""),
            ("unknown", "KilledWorker"),
            ("unknown", "Lost"),
        }
    assert result.failed == sum(r["verdict"] == "unknown" for r in result.rows)


def test_chunks_cut_the_points_in_order_large_first_single_last() -> None:
    for workers in (1, 2, 3, 8):
        for count in range(0, 80, 3):
            points = list(range(count))
            cut = chunks(points, workers)  # type: ignore[arg-type]
            assert [p for chunk in cut for p in chunk] == points
            sizes = [len(chunk) for chunk in cut]
            assert all(1 <= n <= MAX_CHUNK for n in sizes)
            assert sizes == sorted(sizes, reverse=True)
            assert not sizes or sizes[-1] == 1
            assert len(cut) <= max(count, 0) and (count < 8 * workers or len(cut) < count)


def test_a_chunk_answers_each_point_alone_and_retries_only_the_failing_one(
    tmp_path: Path,
) -> None:
    log = tmp_path / "calls.txt"
    compute = fake(log, fail_k1=2.0)
    chunk = tuple(((("k1", k1), ("k2", 1.0))) for k1 in (1.0, 2.0, 3.0))
    outcomes = answer_chunk(compute, None, chunk, 2)
    assert [ok for ok, _ in outcomes] == [True, False, True]
    assert outcomes[1][1] == "ValueError: boom at k1 = 2.0"
    assert outcomes[0][1] == compute(None, chunk[0])
    assert calls(log).count("2.0,1.0") == 3 and calls(log).count("1.0,1.0") == 2
