"""Test configuration: a fixed, bounded, derandomised hypothesis profile.

``HYPOTHESIS_PROFILE=dev`` runs more examples with fresh randomness locally; CI and the
default run use ``ci`` so every run explores the same examples.
"""

from __future__ import annotations

import os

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
