"""Test configuration: a fixed, bounded, derandomised hypothesis profile; a per-run derivation
cache; the work units of a parallel run; values computed once per run for every worker.

``HYPOTHESIS_PROFILE=dev`` runs more examples with fresh randomness locally; CI and the
default run use ``ci`` so every run explores the same examples.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import pickle
from collections.abc import Callable, Iterator
from typing import TypeVar, cast

import pytest
from hypothesis import HealthCheck, settings

T = TypeVar("T")

settings.register_profile(
    "ci",
    max_examples=30,
    derandomize=True,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.register_profile("dev", max_examples=300, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def worker_id(request: pytest.FixtureRequest) -> str:
    """pytest-xdist's worker name (``gw0``, ...), or ``master`` without xdist (when the
    plugin is not installed its own fixture of that name is missing, so this one stands in)."""
    workerinput = getattr(request.config, "workerinput", None)
    return "master" if workerinput is None else str(workerinput["workerid"])


@pytest.fixture(autouse=True, scope="session")
def _derivation_cache_in_tmp(
    tmp_path_factory: pytest.TempPathFactory, worker_id: str
) -> Iterator[None]:
    """Every test (and every CLI subprocess it starts) uses a fresh per-run cache folder,
    never the user's ~/.cache/viscert (viscert.models.derivation_cache).

    Under pytest-xdist (``make test`` runs ``-n auto``) the workers of one run share one
    folder, so that each derivation runs once per run, not once per worker: the cache is
    made for processes racing on one key (atomic renames, checksummed files).
    """
    from viscert.models.derivation_cache import CACHE_ENV

    before = os.environ.get(CACHE_ENV)
    if worker_id == "master":
        folder = tmp_path_factory.mktemp("viscert-cache")
    else:  # every worker's base temp lies in the run's common one
        folder = tmp_path_factory.getbasetemp().parent / "viscert-cache"
        folder.mkdir(exist_ok=True)
    os.environ[CACHE_ENV] = str(folder)
    yield
    if before is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = before


# ---------------------------------------------------------------- scheduling under xdist
#: Test files measured slowest (``pytest --durations=60`` and per-file sums, issue 13), in
#: that order: their tests are handed out first, so that the last work units of a run are
#: short ones and the workers finish together (longest first). Only an order, never a
#: selection: a file missing here, or renamed, just runs in collection order after these.
SLOW_FIRST = (
    "tests/test_mission_verdict.py",
    "tests/test_reach_kernel.py",
    "tests/test_measured_map.py",
    "tests/test_mission_tune.py",
    "tests/test_refutation.py",
    "tests/test_notebooks.py",
    "tests/test_sampled_mission.py",
    "tests/test_sampled_tuning.py",
    "tests/test_convoy_mission.py",
    "tests/test_tuning.py",
    "tests/test_startup.py",
    "tests/test_derivation_cache.py",
    "tests/test_wheel.py",
    "tests/test_sweep_dask.py",
)
#: Fixture scopes whose value a worker computes for the tests it runs: tests that share one
#: must run on one worker, or each worker computes it again.
SHARED_SCOPES = ("module", "class", "package")


def _shares_a_module_fixture(item: pytest.Item) -> bool:
    """Whether ``item`` uses a fixture of a scope in :data:`SHARED_SCOPES`."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    return any(
        defs and defs[-1].scope in SHARED_SCOPES
        for name in info.names_closure
        if (defs := info.name2fixturedefs.get(name))
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Work units for ``pytest -n N --dist loadgroup`` (``make test``), and their order.

    A test that uses a module-scoped fixture (a tuned plan, a tube, a kernel) joins its file's
    ``xdist_group``, so the fixture is computed once, on one worker; every other test is its
    own unit and goes to whichever worker is free (``--dist loadfile`` kept whole files
    together, and the longest file bounded the run). The units of :data:`SLOW_FIRST` files
    come first (stable sort: the collection order otherwise). Without xdist the marks are
    inert and only the order changes.
    """
    for item in items:
        if item.get_closest_marker("xdist_group") is None and _shares_a_module_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))
    rank = {path: i for i, path in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::", 1)[0], len(rank)))


# ---------------------------------------------------------- results shared by the workers
@pytest.fixture(scope="session")
def shared_result(
    tmp_path_factory: pytest.TempPathFactory, worker_id: str
) -> Callable[[str, Callable[[], T]], T]:
    """``shared_result(key, compute)``: ``compute()`` once per test run, whichever worker asks
    first; the others (and later asks) load its pickle.

    For the expensive values several test files or workers need (a tuned mission plan: ~15 s
    each on the idle machine). The folder is this run's own (under xdist the workers' common
    base temp, otherwise this process's), so a value can never come from an earlier run or
    from other code: ``key`` only has to name the inputs of ``compute`` within the run. A
    lock file (``fcntl.flock``) makes the other workers wait for the one computing instead
    of computing it again; the pickle is renamed into place, so a reader sees all or nothing.
    """
    if worker_id == "master":
        folder = tmp_path_factory.mktemp("shared-results")
    else:
        folder = tmp_path_factory.getbasetemp().parent / "shared-results"
        folder.mkdir(exist_ok=True)
    local: dict[str, object] = {}

    def get(key: str, compute: Callable[[], T]) -> T:
        if key in local:
            return cast(T, local[key])
        name = hashlib.sha256(key.encode("utf-8")).hexdigest()[:32]
        target = folder / f"{name}.pickle"
        with open(folder / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                if target.exists():
                    value = pickle.loads(target.read_bytes())
                else:
                    value = compute()
                    partial = folder / f"{name}.{worker_id}.partial"
                    partial.write_bytes(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
                    partial.replace(target)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)
        local[key] = value
        return value

    return get
