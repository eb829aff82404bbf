"""The scenario of the tests about the paper's law (``los``, with the leader-velocity
feed-forward).

The default law is ``los-measured`` (what a camera-only follower can run) and the default gains
are (k1, k2) = (2, 2). Tests whose oracle is a closed form of the paper's law, or whose numbers
were derived for it, use :func:`paper_scenario`: the default formation and leader bounds with
``law = los`` and the gains (2, 1) those tests were written for; the mission tests of that
kind use :func:`paper_map`.
"""

from __future__ import annotations

import dataclasses
import tomllib

from viscert.models.cellmap import CellMap
from viscert.models.map_format import default_map_text, parse_map
from viscert.models.parameters import FollowerLaw, Gains, LawKind, Scenario, default_scenario

#: The gains of the paper-law tests (certified for ``los``; refuted for ``los-measured``).
PAPER_GAINS = (2.0, 1.0)
#: The same choice on the command line.
PAPER_FLAGS = ("--law", "los", "--k1", "2", "--k2", "1")


def paper_scenario() -> Scenario:
    """The default formation under the paper's law, gains :data:`PAPER_GAINS`."""
    return dataclasses.replace(
        default_scenario(), law=FollowerLaw(LawKind.LOS), gains=Gains(*PAPER_GAINS)
    )


def paper_map_text() -> str:
    """The built-in map's TOML with ``law = "los"`` (for ``check-mission --map``)."""
    text = default_map_text()
    line = 'law = "los-measured"'
    if text.count(line) != 1:
        raise AssertionError(f"the built-in map names its law once: {line!r}")
    return text.replace(line, 'law = "los"')


def paper_map() -> CellMap:
    """The built-in map (gains as in the file) under the paper's law: the mission tests whose
    numbers (gains, radii, clearances) were derived for ``los``."""
    return parse_map(tomllib.loads(paper_map_text()))
