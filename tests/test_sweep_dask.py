"""``viscert sweep`` on real Dask clusters: a ``dask scheduler`` and two ``dask worker``
processes started here on 127.0.0.1 give the same bytes as the embedded local cluster and the
same rows as one ``viscert certify`` per point; a worker killed mid-sweep loses no point."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import cast

import pytest
from viscert.cli.main import main

BIN = Path(sys.executable).parent
#: A small sweep: 2 x 3 points of the line-of-sight law, certified and refuted ones.
SPEC = """
question = "certify"
[fixed]
law = "los"
[axes]
w_lm = [0.3, 0.6]
k1 = [1.0, 2.0, 3.0]
"""
#: Seconds to wait for a cluster to come up, and for one sweep.
START_TIMEOUT_S = 60
SWEEP_TIMEOUT_S = 240


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start(*argv: str) -> subprocess.Popen[bytes]:
    """A process in its own group (killed whole: a worker and what it spawned)."""
    return subprocess.Popen(
        [str(BIN / "dask"), *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def stop(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)


def start_worker(address: str, name: str) -> subprocess.Popen[bytes]:
    return start(
        "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-nanny",
        "--no-dashboard", "--host", "127.0.0.1", "--name", name,
    )  # fmt: skip


def wait_for_workers(address: str, count: int) -> None:
    from distributed import Client

    with Client(address, timeout=START_TIMEOUT_S) as client:
        client.wait_for_workers(count, timeout=START_TIMEOUT_S)


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    """The address of a scheduler with two single-threaded workers."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    processes = [start("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")]
    try:
        processes += [start_worker(address, f"w{k}") for k in (1, 2)]
        wait_for_workers(address, 2)
        yield address
    finally:
        for process in reversed(processes):
            stop(process)


def sweep(spec: Path, out: Path, *options: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [str(BIN / "viscert"), "sweep", str(spec), "--out", str(out), *options],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def finished(process: subprocess.Popen[bytes]) -> None:
    out, err = process.communicate(timeout=SWEEP_TIMEOUT_S)
    assert process.returncode == 0, err.decode()
    assert b"computed" in out


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "spec.toml"
    path.write_text(SPEC, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def embedded(spec_file: Path) -> bytes:
    """The table of the embedded local cluster, one worker process (the cluster has two)."""
    out = spec_file.parent / "embedded.csv"
    finished(sweep(spec_file, out, "--workers", "1"))
    return out.read_bytes()


def test_an_existing_cluster_gives_the_embedded_bytes_and_certifys_rows(
    scheduler: str,
    spec_file: Path,
    embedded: bytes,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "cluster.csv"
    finished(sweep(spec_file, out, "--scheduler", scheduler))
    assert out.read_bytes() == embedded
    rows = list(csv.DictReader(io.StringIO(embedded.decode())))
    assert len(rows) == 6 and {r["verdict"] for r in rows} == {"certified", "refuted"}
    for row in rows:  # one `viscert certify` per point: the same certificate
        code = main(["certify", "--law", "los", "--k1", row["k1"], "--w-lm", row["w_lm"], "--json"])
        cert = json.loads(capsys.readouterr().out)
        assert (code == 0) == (row["verdict"] == "certified")
        assert (row["verdict"], row["margin"], row["method"], row["digest"]) == (
            cert["verdict"],
            repr(cert["margin"]),
            cert["method"],
            cert["digest"],
        )


def test_a_worker_killed_mid_sweep_loses_no_point(
    scheduler: str, spec_file: Path, embedded: bytes, tmp_path: Path
) -> None:
    from distributed import Client

    victim = start_worker(scheduler, "victim")
    try:
        wait_for_workers(scheduler, 3)
        with Client(scheduler, timeout=START_TIMEOUT_S) as client:
            address = next(
                a for a, w in client.scheduler_info()["workers"].items() if w["name"] == "victim"
            )
            out = tmp_path / "killed.csv"
            running = sweep(spec_file, out, "--scheduler", scheduler)
            deadline = time.monotonic() + SWEEP_TIMEOUT_S
            while not cast(dict, client.processing()).get(
                address
            ):  # a point is running on the victim
                assert running.poll() is None and time.monotonic() < deadline
                time.sleep(0.02)
            stop(victim)  # SIGKILL while it holds a point
            finished(running)
        assert out.read_bytes() == embedded
    finally:
        stop(victim)


ENVELOPE = """
question = "envelope"
[fixed]
law = "los"
k1 = 3.0
[axes]
alpha_deg = [25.0, 35.0]
k2 = [1.0, 1.5]
[envelope]
of = ["w_lm"]
steps = 4
method = "interval"
"""


def test_an_envelope_atlas_and_json_through_the_cluster(
    scheduler: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import math
    import tomllib

    from viscert.sweep.atlas import grid_of, plot_atlas
    from viscert.sweep.spec import parse_spec

    spec_path = tmp_path / "envelope.toml"
    spec_path.write_text(ENVELOPE, encoding="utf-8")
    out, plot = tmp_path / "envelope.csv", tmp_path / "atlas"
    argv = ["sweep", str(spec_path), "--scheduler", scheduler, "--out", str(out)]
    code = main([*argv, "--plot", str(plot), "--json"])
    answer = json.loads(capsys.readouterr().out)
    assert code == 0 and answer["computed"] == 4 and answer["failed"] == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text(encoding="utf-8"))))
    assert answer["rows"] == rows and answer["columns"] == list(rows[0])
    for row in rows:  # the side faces' closed form k2 alpha lies in the bracket
        closed_form = float(row["k2"]) * math.radians(float(row["alpha_deg"]))
        assert float(row["w_lm_max"]) <= closed_form <= float(row["w_lm_bound"])
    spec = parse_spec(tomllib.loads(ENVELOPE))
    grid, first, second = grid_of(spec, rows)
    assert (first, second) == (["25.0", "35.0"], ["1.0", "1.5"])
    assert grid[1, 0] == float(rows[1]["w_lm_max"])  # alpha 25, k2 1.5
    assert (plot.with_suffix(".png")).stat().st_size > 0
    again = plot_atlas(spec, rows, tmp_path / "again" / "atlas")
    assert again[1].read_bytes() == plot.with_suffix(".svg").read_bytes()
    code = main(argv)  # resumed: nothing to compute, the same table
    assert code == 0 and "4 already in" in capsys.readouterr().out
