"""The package as a user installs it: a wheel, installed NON-editable into a fresh venv.

The editable install of ``make`` maps the source folders onto ``viscert`` with a finder, which
would hide a package left out of ``pyproject.toml`` (it did: ``verify.sos`` was missing from
the wheel once). So this builds the wheel, installs it with ``--no-deps`` into a new venv that
sees the development venv's third-party packages through a ``.pth`` line (the development
venv's own ``.pth`` files, the editable finder among them, are not processed from there), and
runs a smoke set from a directory outside the checkout: certify with the interval and SOS
methods, ``check-sos`` on the file it wrote, ``turn``, and the Python API.
"""

from __future__ import annotations

import json
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Wall-time budget [s] of each step (a build or a viscert process on a busy 2-core machine).
STEP_TIMEOUT = 300


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        args, cwd=cwd, capture_output=True, text=True, timeout=STEP_TIMEOUT, check=False
    )


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    pip_wheel = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation"]
    build = _run([*pip_wheel, "-w", str(out), str(ROOT)], cwd=out)
    assert build.returncode == 0, build.stderr
    (path,) = out.glob("viscert-*.whl")
    return path


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with the wheel installed non-editable; returns its bin/ folder."""
    env_dir = tmp_path_factory.mktemp("venv")
    venv.EnvBuilder(with_pip=True).create(env_dir)
    bin_dir = env_dir / "bin"
    python = bin_dir / "python"
    purelib = "import sysconfig; print(sysconfig.get_path('purelib'))"
    site = _run([str(python), "-c", purelib], env_dir)
    (Path(site.stdout.strip()) / "dev_dependencies.pth").write_text(
        sysconfig.get_path("purelib") + "\n", encoding="utf-8"
    )
    install = _run([str(python), "-m", "pip", "install", "--no-deps", "-q", str(wheel)], env_dir)
    assert install.returncode == 0, install.stderr
    return bin_dir


def test_the_wheel_holds_one_import_package_and_the_map_data(wheel: Path) -> None:
    """Only ``viscert`` at the top (no ``models``/``verify``), each sub-package, the map data."""
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"viscert"}
    assert "viscert/invariance/sos/__init__.py" in names
    assert any(n.startswith("viscert/models/data/") and n.endswith(".toml") for n in names)
    sources = {p.parent for root in ("verify", "models") for p in (ROOT / root).rglob("*.py")}
    for folder in sources:
        rel = folder.relative_to(ROOT)
        mapped = ("viscert/models" if rel.parts[0] == "models" else "viscert") + "".join(
            "/" + part for part in rel.parts[1:]
        )
        assert f"{mapped}/__init__.py" in names, f"{rel} is missing from the wheel"


def test_certify_interval_and_sos_then_check_sos_outside_the_checkout(
    installed: Path, tmp_path: Path
) -> None:
    viscert = str(installed / "viscert")
    interval = _run([viscert, "certify", "--method", "interval", "--json"], tmp_path)
    assert interval.returncode == 0, interval.stderr
    assert json.loads(interval.stdout)["verdict"] == "certified"
    sos_file = tmp_path / "sos.json"
    sos = _run([viscert, "certify", "--method", "sos", "--sos-file", str(sos_file)], tmp_path)
    assert sos.returncode == 0, sos.stderr
    check = _run([viscert, "check-sos", str(sos_file)], tmp_path)
    assert check.returncode == 0, check.stderr
    assert "verified" in check.stdout


def test_turn_and_the_python_api_outside_the_checkout(installed: Path, tmp_path: Path) -> None:
    turn = _run(
        [
            str(installed / "viscert"),
            "turn",
            "--r0",
            "0.2",
            "--rd",
            "1.5",
            "--width",
            "3",
            "--next-width",
            "3",
            "--follower-offset",
            "0.1",
            "--json",
        ],
        tmp_path,
    )
    assert turn.returncode == 0, turn.stderr
    assert json.loads(turn.stdout)["feasible"] is True
    script = (
        "import importlib.util, viscert\n"
        "from viscert.invariance.certify import certify\n"
        "from viscert.models.parameters import default_scenario\n"
        "from viscert.models.map_format import default_map\n"
        "assert importlib.util.find_spec('models') is None\n"
        "assert importlib.util.find_spec('verify') is None\n"
        "assert '/site-packages/viscert/' in viscert.__file__.replace('\\\\', '/') + '/'\n"
        "print(certify(default_scenario()).verdict.value, len(default_map().cells))\n"
    )
    api = _run([str(installed / "python"), "-c", script], tmp_path)
    assert api.returncode == 0, api.stderr
    verdict, cells = api.stdout.split()
    assert verdict == "certified" and int(cells) > 0
