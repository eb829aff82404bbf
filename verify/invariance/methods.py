"""The certification methods behind one small interface, registered in one tuple.

:func:`viscert.invariance.certify.certify` dispatches ``method=...`` through :data:`METHODS`
and the CLI takes its ``--method`` choices from :func:`method_names`. This module is light
(no numpy, sympy or solver): each method imports its engine inside :meth:`Method.run`, so
``viscert --help`` and ``import viscert`` never pay for an engine they do not run.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from viscert.invariance.options import MethodOptions
from viscert.models.errors import ParameterError
from viscert.models.parameters import LawKind

if TYPE_CHECKING:
    from viscert.invariance.certificate import Certificate
    from viscert.models.parameters import Scenario


#: The laws the SOS method polynomialises (viscert.invariance.sos.polynomial.COVERED_LAWS).
SOS_LAWS: tuple[LawKind, ...] = (LawKind.LOS, LawKind.LOS_MEASURED)


class MethodName(enum.StrEnum):
    """The ``method`` strings of the API, the CLI and the certificate JSON (byte-identical)."""

    AUTO = "auto"
    SAMPLING = "sampling"
    INTERVAL = "interval"
    SOS = "sos"


class Method(Protocol):
    """One way to answer "does F keep L in view on all of dK?" with a Certificate."""

    @property
    def name(self) -> MethodName:
        """The method's name: the ``method=`` / ``--method`` string."""
        ...

    @property
    def summary(self) -> str:
        """One line: what a verdict of this method means."""
        ...

    def applies_to(self, scenario: Scenario) -> str | None:
        """None if the method covers ``scenario``, else what it expects of ``scenario.law``."""
        ...

    def run(self, scenario: Scenario, *, options: MethodOptions) -> Certificate:
        """The certificate of ``scenario``; CERTIFIED only from a sound argument."""
        ...


@dataclass(frozen=True)
class Sampling:
    """Dense vectorised evaluation of the worst-case hdot on dK: a falsifier."""

    name: MethodName = MethodName.SAMPLING
    summary: str = "REFUTED (a checked counterexample) or UNKNOWN, never CERTIFIED"

    def applies_to(self, scenario: Scenario) -> str | None:
        return None

    def run(self, scenario: Scenario, *, options: MethodOptions) -> Certificate:
        from viscert.invariance.certify import run_sampling

        return run_sampling(scenario, options)


@dataclass(frozen=True)
class Interval:
    """Interval branch and bound on every face, each proved box re-checked in arb."""

    name: MethodName = MethodName.INTERVAL
    summary: str = "CERTIFIED only if every face is, REFUTED if any face is, else UNKNOWN"

    def applies_to(self, scenario: Scenario) -> str | None:
        return None

    def run(self, scenario: Scenario, *, options: MethodOptions) -> Certificate:
        from viscert.invariance.certify import run_interval

        return run_interval(scenario, options)


@dataclass(frozen=True)
class Auto:
    """Sampling first (cheap), the interval method only if sampling refuted nothing."""

    name: MethodName = MethodName.AUTO
    summary: str = "the sampling refutation if there is one, else the interval verdict"

    def applies_to(self, scenario: Scenario) -> str | None:
        return None

    def run(self, scenario: Scenario, *, options: MethodOptions) -> Certificate:
        from viscert.invariance.certify import run_auto

        return run_auto(scenario, options)


@dataclass(frozen=True)
class Sos:
    """One SDP of Putinar certificates, rounded and checked in exact rational arithmetic."""

    name: MethodName = MethodName.SOS
    summary: str = "CERTIFIED after the exact check, else UNKNOWN; never REFUTED"

    def applies_to(self, scenario: Scenario) -> str | None:
        if scenario.law.kind in SOS_LAWS:
            return None
        return " or ".join(k.value for k in SOS_LAWS) + " (the laws the SOS method covers)"

    def run(self, scenario: Scenario, *, options: MethodOptions) -> Certificate:
        from viscert.invariance.sos import certify_sos

        return certify_sos(scenario)


#: Every method ``certify`` dispatches to, in the order the CLI lists them.
METHODS: tuple[Method, ...] = (Auto(), Sampling(), Interval(), Sos())


def method_names() -> tuple[str, ...]:
    """The ``method`` strings, in registry order (the CLI's ``--method`` choices)."""
    return tuple(str(m.name) for m in METHODS)


def method_named(name: str) -> Method:
    """The registered method called ``name``; ParameterError "method" for any other value."""
    for method in METHODS:
        if method.name == name:
            return method
    raise ParameterError("method", name, "one of " + ", ".join(method_names()))
