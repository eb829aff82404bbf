"""The Dask client of a sweep: an embedded local cluster, or an existing one by address.

``distributed`` is imported here, on use, so that ``viscert --help`` never pays for it.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from viscert.models.errors import ParameterError

#: Most worker processes of the embedded cluster.
MAX_WORKERS = 256
#: A worker that dies while running a task gets it retried this many times on other workers
#: (Dask's ``allowed-failures``) before the task fails with KilledWorker.
ALLOWED_FAILURES = 3
#: Seconds to wait for an existing scheduler to answer.
CONNECT_TIMEOUT_S = 10
#: Seconds to wait for the embedded workers to start.
START_TIMEOUT_S = 120
#: Dask settings of the embedded cluster that cut the background work sharing the cores with
#: the certificates. Measured with 2 idle workers: the client process (scheduler, client,
#: nannies) used 6.6 % of a core and the workers 5.5 %; with these settings 1.4 % and 1.0 %.
QUIET: tuple[tuple[str, object], ...] = (
    # no statistical profiler sampling the task thread every 10 ms (the dashboard's data;
    # there is no dashboard)
    ("distributed.worker.profile.enabled", False),
    # the event-loop watchdog (a warning when a loop blocks) every 1 s, not 20 ms
    ("distributed.admin.tick.interval", "1s"),
    # the dashboard's CPU / memory samples every 5 s, not 0.5 s
    ("distributed.admin.system-monitor.interval", "5s"),
    # the nanny's memory check of its worker every 0.5 s, not 0.1 s
    ("distributed.worker.memory.monitor-interval", "500ms"),
    # no work stealing: tasks wait at the scheduler (worker-saturation), no worker holds a
    # queue to steal from
    ("distributed.scheduler.work-stealing", False),
)
#: A scheduler address: tcp:// or tls://, a host, a port.
ADDRESS = re.compile(r"(tcp|tls)://[^\s/]+:[0-9]{1,5}")


def check_scheduler(address: str) -> str:
    if not ADDRESS.fullmatch(address):
        raise ParameterError("--scheduler", address, "an address tcp://HOST:PORT")
    return address


def check_workers(workers: int) -> int:
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS:
        raise ParameterError("--workers", workers, f"an integer in [1, {MAX_WORKERS}]")
    return workers


@contextmanager
def sweep_client(scheduler: str | None, workers: int) -> Iterator[Any]:
    """A connected ``distributed.Client``: to ``scheduler``, or to a new local cluster of
    ``workers`` single-threaded processes (closed on exit)."""
    import dask.config
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(check_scheduler(scheduler), timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as err:
            raise ParameterError(
                "--scheduler", scheduler, f"a reachable Dask scheduler ({err})"
            ) from err
        with client:
            yield client
        return
    with dask.config.set(
        {
            "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
            # one task at a time per worker thread (the rest wait at the scheduler): a worker
            # that dies takes only the point it was running with it
            "distributed.scheduler.worker-saturation": 1.0,
            "distributed.worker.daemon": False,
            **dict(QUIET),
        }
    ):
        cluster = LocalCluster(
            n_workers=check_workers(workers),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,  # type: ignore[arg-type]  # None: no dashboard
            silence_logs=logging.ERROR,
            scheduler_port=0,
            host="127.0.0.1",
        )
        with cluster, Client(cluster) as client:
            client.wait_for_workers(workers, timeout=START_TIMEOUT_S)
            yield client
