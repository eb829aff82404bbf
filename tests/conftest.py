"""Test configuration: a fixed, bounded, derandomised hypothesis profile.

``HYPOTHESIS_PROFILE=dev`` runs more examples with fresh randomness locally; CI and the
default run use ``ci`` so every run explores the same examples.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from hypothesis import HealthCheck, settings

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
