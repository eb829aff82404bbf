"""Start-up of a ``viscert certify`` process (issue 13): a warm derivation cache means no sympy.

The first run on a machine derives every face with sympy and fills the cache
(:mod:`viscert.models.derivation_cache`); every later run reads the numeric forms and the
interval programs from it (:mod:`viscert.models.numeric_forms`) and must not import sympy,
nor any engine the certificate does not use (scipy, cvxpy, casadi, matplotlib, dask). Each run
is a real subprocess whose ``sys.modules`` is read at exit; the cold run importing sympy shows
the check can see an import.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

#: Packages a warm ``viscert certify`` of the default formation must not import.
HEAVY = ("sympy", "scipy", "cvxpy", "casadi", "matplotlib", "dask", "distributed", "mpmath")

#: Runs ``viscert certify`` in process and prints, after its JSON, the heavy packages loaded.
_PROBE = """
import contextlib, io, json, sys
from viscert.cli.main import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = main(sys.argv[1:])
heavy = sorted({m.split(".")[0] for m in sys.modules} & set(json.loads(HEAVY)))
print(json.dumps({"code": code, "certificate": json.loads(out.getvalue()), "heavy": heavy}))
"""


def _certify(cache: Path, *flags: str) -> dict[str, Any]:
    env = {**os.environ, "VISCERT_CACHE_DIR": str(cache)}
    code = _PROBE.replace("HEAVY", repr(json.dumps(HEAVY)))
    done = subprocess.run(
        [sys.executable, "-c", code, "certify", "--json", *flags],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=600,
    )
    return json.loads(done.stdout.splitlines()[-1])


@pytest.mark.parametrize("flags", [(), ("--law", "los")], ids=["default", "los"])
def test_a_warm_certify_imports_no_sympy_and_no_engine(
    tmp_path: Path, flags: tuple[str, ...]
) -> None:
    cold = _certify(tmp_path, *flags)
    warm = _certify(tmp_path, *flags)
    assert "sympy" in cold["heavy"]  # the first run derives: the probe sees the import
    assert warm["heavy"] == []
    for run in (cold, warm):
        assert run["code"] == 0
        assert run["certificate"]["verdict"] == "certified"
    assert warm["certificate"]["digest"] == cold["certificate"]["digest"]


def test_a_warm_refutation_still_proves_its_counterexample(tmp_path: Path) -> None:
    """A refuted run needs the symbolic face (its point moved onto it): it may import sympy,
    and it gives the verdict and counterexample of a cold run."""
    flags = ("--law", "los", "--k2", "0.5")
    cold = _certify(tmp_path, *flags)
    warm = _certify(tmp_path, *flags)
    assert cold["code"] == warm["code"] == 1
    assert cold["certificate"] == warm["certificate"] | {"timing": cold["certificate"]["timing"]}
