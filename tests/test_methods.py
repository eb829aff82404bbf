"""The method registry: one tuple, unique names, the CLI's choices, certify's dispatch."""

from __future__ import annotations

import dataclasses

import pytest
from viscert.cli.certify import CHOICE_KEYS
from viscert.invariance.certify import certify
from viscert.invariance.methods import METHODS, MethodName, method_named, method_names
from viscert.models.errors import ParameterError
from viscert.models.parameters import FollowerLaw, LawKind, default_scenario


def test_registry_names_are_unique_and_cover_every_method_name() -> None:
    names = [m.name for m in METHODS]
    assert len(names) == len(set(names))
    assert set(names) == set(MethodName)
    assert all(m.summary for m in METHODS)


def test_cli_method_choices_are_the_registry() -> None:
    assert CHOICE_KEYS["method"] == method_names() == tuple(str(m.name) for m in METHODS)
    assert method_names() == ("auto", "sampling", "interval", "sos")


def test_method_strings_are_byte_identical_to_the_enum() -> None:
    for name in MethodName:
        assert name == name.value and str(name) == name.value and f"{name}" == name.value


@pytest.mark.parametrize("bad", ["Auto", "", "intervals", None, 3])
def test_an_unknown_method_is_a_parameter_error_naming_method(bad: object) -> None:
    with pytest.raises(ParameterError, match=r"^method: got .*, expected one of auto, sampling"):
        method_named(bad)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"^method: "):
        certify(default_scenario(), method=bad)  # type: ignore[arg-type]


def test_sos_applies_to_the_line_of_sight_laws_only() -> None:
    sos = method_named("sos")
    los = dataclasses.replace(default_scenario(), law=FollowerLaw(LawKind.LOS))
    measured = dataclasses.replace(default_scenario(), law=FollowerLaw(LawKind.LOS_MEASURED))
    fixed = dataclasses.replace(los, law=FollowerLaw(LawKind.FIXED, 0.0))
    assert sos.applies_to(los) is None and sos.applies_to(measured) is None
    assert sos.applies_to(fixed) == "los or los-measured (the laws the SOS method covers)"
    assert all(m.applies_to(fixed) is None for m in METHODS if m.name != MethodName.SOS)
    with pytest.raises(ParameterError, match=r"^law: got 'fixed', expected los or los-measured"):
        certify(fixed, method="sos")


@pytest.mark.parametrize("name", ["sampling", "interval", "auto"])
def test_certify_dispatches_through_the_registry(name: str) -> None:
    """The certificate names the method that ran and the one requested."""
    cert = certify(default_scenario(), method=name, grid=64)
    assert cert.extra["requested_method"] == name
    ran = {"sampling": "sampling", "interval": "interval", "auto": "interval"}[name]
    assert cert.method == ran
    assert ("sampling" in cert.extra) is (name == "auto")
