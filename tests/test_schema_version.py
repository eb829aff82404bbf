"""``schema_version`` (the int 1) in every JSON a user keeps, and the SOS reader's check of it."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest
from viscert.cli.main import main
from viscert.cli.region import region_json
from viscert.cli.tune_scenario import tune_json
from viscert.gains.tuning import LIMIT_MARGIN, ULTIMATE_FILL
from viscert.invariance import certificate as certificate_module
from viscert.invariance.certify import certify
from viscert.invariance.sos import certificate_file as sos_file
from viscert.invariance.sos import sos_search
from viscert.models.errors import ParameterError
from viscert.models.parameters import default_scenario

#: Values of ``schema_version`` that no reader may take for version 1.
NOT_VERSION_1 = [2, 0, -1, "1", 1.0, True, None, [1]]


def _version_is_one(data: dict[str, object]) -> None:
    assert type(data["schema_version"]) is int and data["schema_version"] == 1


@pytest.fixture(scope="module")
def cert():
    return certify(default_scenario(), method="sampling", grid=16)


@pytest.fixture(scope="module")
def sos_text() -> str:
    scenario = default_scenario()
    run = sos_search(scenario, degree=4, mode="margin")
    assert run.certificates
    return sos_file.dumps(scenario, run.degree, run.certificates)


def test_certificate_json_has_schema_version(cert) -> None:
    _version_is_one(cert.to_json())
    _version_is_one(json.loads(cert.dumps()))
    assert cert.body()["schema_version"] == certificate_module.SCHEMA_VERSION == 1


def test_cli_certify_json_has_schema_version(capsys) -> None:
    main(["certify", "--method", "sampling", "--grid", "16", "--json"])
    _version_is_one(json.loads(capsys.readouterr().out))


def test_region_and_tune_json_have_schema_version(cert) -> None:
    region = SimpleNamespace(
        k2_min=1.0,
        k2_min_lower=0.9,
        vertices=[(1.0, 1.0)],
        halfplanes=[(1.0, 0.0, 2.0)],
        box=(20.0, 20.0),
        empty=False,
        empty_reason="",
        points=[],
        rounds=1,
        cuts=1,
        seconds=0.0,
        k2_query=None,
    )
    _version_is_one(region_json(region, cert.scenario))
    tuned = SimpleNamespace(
        k1=2.0,
        k2=1.0,
        margin=0.1,
        eps_r=0.02,
        ultimate=None,
        actuators=[],
        constraints=[],
        lp_margin=0.1,
        limit_margin=LIMIT_MARGIN,
        ultimate_fill=ULTIMATE_FILL,
        rounds=1,
        certificate=cert,
    )
    out = tune_json(tuned)
    _version_is_one(out)
    _version_is_one(out["certificate"])


def test_sos_file_carries_and_accepts_schema_version(sos_text: str) -> None:
    data = json.loads(sos_text)
    _version_is_one(data)
    ok, messages = sos_file.verify_text(sos_text)
    assert ok, messages
    # A file written before the key existed is read as version 1.
    del data["schema_version"]
    assert sos_file.verify_text(json.dumps(data))[0]


@pytest.mark.parametrize("bad", NOT_VERSION_1, ids=repr)
def test_sos_reader_rejects_another_schema_version(sos_text: str, bad: object) -> None:
    data = json.loads(sos_text)
    data["schema_version"] = bad
    with pytest.raises(ParameterError, match=r"^schema_version: got .*, expected 1"):
        sos_file.verify_text(json.dumps(data))


def test_check_sos_exits_2_naming_schema_version(
    sos_text: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = json.loads(sos_text)
    data["schema_version"] = 2
    path = tmp_path / "cert.sos.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    assert main(["check-sos", str(path)]) == 2
    err = capsys.readouterr().err
    assert err == "viscert: error: schema_version: got 2, expected 1 (an integer)\n"
