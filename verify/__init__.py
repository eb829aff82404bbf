"""viscert: prove that a follower robot keeps its leader in view (Panagou & Kumar 2012).

The public surface, each name from its home module::

    from viscert import Scenario, default_scenario, certify, Verdict

    cert = certify(default_scenario(), method="auto")
    assert cert.verdict is Verdict.CERTIFIED

- inputs: :class:`Scenario` (frozen; built from :class:`Sensor`, :class:`Formation`,
  :class:`LeaderBounds`, :class:`Gains`, :class:`FollowerLaw` with its :class:`LawKind`),
  :func:`default_scenario`, and :class:`ParameterError` ("field: got X, expected Y") for
  every invalid input;
- one parameter set: :func:`certify` (methods in :data:`METHODS`, :func:`certify_sos` for
  the SOS certificate alone) -> :class:`Certificate` with its :class:`Verdict`,
  :class:`FaceResult` per face and :class:`Counterexample`;
- gains: :func:`gain_region` -> :class:`GainRegion`, :func:`tune` -> :class:`TuneResult`;
- missions: :class:`CellMap` from :func:`load_map` / :func:`default_map`,
  :func:`tune_mission` and :func:`check_mission` -> :class:`MissionPlan`, and one corner's
  safe turning radius :func:`turn_interval` of a :class:`TurnGeometry` -> :class:`TurnInterval`.

``import viscert`` is cheap: a name is imported from its home module on first access
(PEP 562 ``__getattr__`` over :data:`_HOME`), since the certifier pulls in sympy and the
tuning and mission modules pull in cvxpy and scipy. tests/test_public_api.py checks that
every name resolves to its home module's object and that ``import viscert`` loads none of
scipy, cvxpy, casadi, matplotlib.
"""

from __future__ import annotations

import importlib

#: typing.TYPE_CHECKING without importing typing (~7 ms); type checkers take it as True.
TYPE_CHECKING = False
if TYPE_CHECKING:  # the same names, eagerly, for type checkers and editors
    from viscert.gains.region import GainRegion, gain_region
    from viscert.gains.tuning import TuneResult, tune
    from viscert.invariance.certificate import Certificate, Counterexample, FaceResult, Verdict
    from viscert.invariance.certify import certify
    from viscert.invariance.methods import METHODS
    from viscert.invariance.sos import certify_sos
    from viscert.mission.plan import MissionPlan
    from viscert.mission.tune import check_mission, tune_mission
    from viscert.models.cellmap import CellMap
    from viscert.models.errors import ParameterError
    from viscert.models.map_format import default_map, load_map
    from viscert.models.parameters import (
        FollowerLaw,
        Formation,
        Gains,
        LawKind,
        LeaderBounds,
        Scenario,
        Sensor,
        default_scenario,
    )
    from viscert.models.turning import TurnGeometry, TurnInterval, turn_interval

#: Every public name -> the module it lives in (and is imported from on first access).
_HOME: dict[str, str] = {
    # inputs
    "Scenario": "viscert.models.parameters",
    "Sensor": "viscert.models.parameters",
    "Formation": "viscert.models.parameters",
    "LeaderBounds": "viscert.models.parameters",
    "Gains": "viscert.models.parameters",
    "FollowerLaw": "viscert.models.parameters",
    "LawKind": "viscert.models.parameters",
    "default_scenario": "viscert.models.parameters",
    "ParameterError": "viscert.models.errors",
    # one parameter set
    "certify": "viscert.invariance.certify",
    "METHODS": "viscert.invariance.methods",
    "certify_sos": "viscert.invariance.sos",
    "Certificate": "viscert.invariance.certificate",
    "Counterexample": "viscert.invariance.certificate",
    "FaceResult": "viscert.invariance.certificate",
    "Verdict": "viscert.invariance.certificate",
    # gains
    "gain_region": "viscert.gains.region",
    "GainRegion": "viscert.gains.region",
    "tune": "viscert.gains.tuning",
    "TuneResult": "viscert.gains.tuning",
    # missions
    "CellMap": "viscert.models.cellmap",
    "load_map": "viscert.models.map_format",
    "default_map": "viscert.models.map_format",
    "tune_mission": "viscert.mission.tune",
    "check_mission": "viscert.mission.tune",
    "MissionPlan": "viscert.mission.plan",
    "turn_interval": "viscert.models.turning",
    "TurnGeometry": "viscert.models.turning",
    "TurnInterval": "viscert.models.turning",
}

__all__ = [
    "METHODS",
    "CellMap",
    "Certificate",
    "Counterexample",
    "FaceResult",
    "FollowerLaw",
    "Formation",
    "GainRegion",
    "Gains",
    "LawKind",
    "LeaderBounds",
    "MissionPlan",
    "ParameterError",
    "Scenario",
    "Sensor",
    "TuneResult",
    "TurnGeometry",
    "TurnInterval",
    "Verdict",
    "certify",
    "certify_sos",
    "check_mission",
    "default_map",
    "default_scenario",
    "gain_region",
    "load_map",
    "tune",
    "tune_mission",
    "turn_interval",
]


def __getattr__(name: str) -> object:
    """Import a public name from its home module on first access (PEP 562)."""
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'viscert' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value  # later accesses skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
