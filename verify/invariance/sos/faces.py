"""The symbolic faces the SOS method polynomialises: the paper's triangle or a footprint's.

Each face comes with the affine parts of hdot on it (:func:`viscert.models.lie.face_split`,
one symbolic source for every method); :mod:`viscert.invariance.sos.polynomial` turns them
into polynomials. A footprint edge is covered when its parts are of the paper's kinds
(:func:`refuse_footprint_forms`).
"""

from __future__ import annotations

from functools import cache

from viscert.models.errors import ParameterError
from viscert.models.footprint import Footprint
from viscert.models.lie import face_split
from viscert.models.parameters import LawKind, Scenario
from viscert.models.visibility import Face, boundary_faces


@cache
def _symbolic_faces(kind: LawKind, include_collision: bool) -> tuple[tuple[Face, tuple], ...]:
    return tuple((f, face_split(kind, f).parts()) for f in boundary_faces(include_collision))


@cache
def _footprint_faces(
    kind: LawKind, footprint: Footprint, mode: str
) -> tuple[tuple[Face, tuple], ...]:
    from viscert.models.footprint_faces import footprint_faces

    return tuple((f, face_split(kind, f).parts()) for f in footprint_faces(footprint, mode))


def symbolic_faces(scenario: Scenario) -> tuple[tuple[Face, tuple], ...]:
    """Every face of the scenario's dK (the paper's triangle or its footprint's) with the
    symbolic parts of hdot on it (:func:`viscert.models.lie.face_split`)."""
    if scenario.footprint is None:
        return _symbolic_faces(scenario.law.kind, scenario.include_collision)
    refuse_footprint_forms(scenario.footprint)
    return _footprint_faces(scenario.law.kind, scenario.footprint, scenario.collision_mode)


def refuse_footprint_forms(footprint: Footprint) -> None:
    """ParameterError "footprint" unless every edge is polynomial here: a bearing edge (its
    line through F: phi fixed, rho free) or a range edge at a constant x (n = (n_x, 0):
    rho = c / (n_x cos phi), a power of cos phi in the denominator, and phi enters hdot as
    phi sin(phi) / cos(phi)^k as on the paper's front face). A slanted range edge puts
    phi cos(phi) (phi odd in sin phi: no polynomial enclosure on both sides of phi = 0)
    and (n . u(phi))^k denominators in hdot; a distance edge puts sqrt(rho^2 - d^2) or the
    edge parameter in it: neither is polynomialised yet."""
    from viscert.models.footprint_faces import edge_forms

    for i, (form, ((_, ny), _)) in enumerate(
        zip(edge_forms(footprint), footprint.edges(), strict=True)
    ):
        if form == "bearing" or (form == "range" and ny == 0):
            continue
        shape = "a slanted range" if form == "range" else f"a {form}"
        raise ParameterError(
            "footprint",
            footprint.to_json(),
            f"edges the SOS method polynomialises (edge {i} is {shape} edge: only edges on "
            "lines through F or at a constant x are covered): use --method interval",
        )
