"""The symbolic faces the SOS method polynomialises: the paper's triangle or a footprint's.

Each face comes with the affine parts of hdot on it (:func:`viscert.models.lie.face_split`,
one symbolic source for every method); :mod:`viscert.invariance.sos.polynomial` turns them
into polynomials. Every footprint edge is covered: bearing edges and edges at a constant x
in the paper's forms, slanted and distance edges in their own frame
(:mod:`viscert.invariance.sos.edge_frame`, :func:`framed_index`).
"""

from __future__ import annotations

from functools import cache

from viscert.models import symbols as s
from viscert.models.footprint import Footprint
from viscert.models.lie import face_split, polar_split
from viscert.models.parameters import LawKind, Scenario
from viscert.models.visibility import Face, boundary_faces


@cache
def _symbolic_faces(kind: LawKind, include_collision: bool) -> tuple[tuple[Face, tuple], ...]:
    return tuple((f, face_split(kind, f).parts()) for f in boundary_faces(include_collision))


@cache
def _footprint_faces(
    kind: LawKind, footprint: Footprint, mode: str
) -> tuple[tuple[Face, tuple], ...]:
    from viscert.models.footprint_faces import bearing_parametrised_edge, footprint_faces

    out = []
    for face in footprint_faces(footprint, mode):
        index = framed_index(footprint, face.name)
        if index is None:
            out.append((face, face_split(kind, face).parts()))
            continue
        edge = bearing_parametrised_edge(footprint, index)
        rho = dict(edge.fixed)[s.rho]
        # The polar model's parts with rho = c / (n . u) substituted, before trigsimp: no
        # multiple angles, the denominators literal powers of n . u (edge_frame.py).
        parts = tuple(p.subs(s.rho, rho) for p in polar_split(kind, edge.h).parts())
        out.append((edge, parts))
    return tuple(out)


@cache
def _framed(footprint: Footprint) -> tuple[bool, ...]:
    from viscert.models.footprint_faces import edge_forms

    v = footprint.exact
    # tan of the widest |bearing| of the footprint, and of each edge's (x > 0 off F): exact.
    widest = max(abs(y) / x for x, y in v if x)
    out = []
    for i, (form, ((_, ny), c)) in enumerate(
        zip(edge_forms(footprint), footprint.edges(), strict=True)
    ):
        if c == 0:  # through F: a bearing edge
            out.append(False)
            continue
        a, b = v[i], v[(i + 1) % len(v)]  # both off F (c != 0)
        narrow = max(abs(y) / x for x, y in (a, b)) < widest
        out.append(ny != 0 or form == "distance" or narrow)
    return tuple(out)


def framed_index(footprint: Footprint, name: str) -> int | None:
    """The index of edge face ``name`` if it is polynomialised in its own frame
    (:mod:`viscert.invariance.sos.edge_frame`): its line misses F and it is slanted, a
    distance edge, or at a constant x but narrower than the footprint's widest bearing (the
    paper's form proves such an edge on |phi| <= that bearing, far along its line outside the
    footprint, where hdot may well be positive). None for every other face: bearing edges and
    range edges at a constant x spanning the widest bearing keep the paper's forms (so the
    triangle gives today's polynomials), corners and the collision arc have theta alone
    free."""
    if not name.startswith("edge") or not name.removeprefix("edge").isdigit():
        return None
    index = int(name.removeprefix("edge"))
    return index if _framed(footprint)[index] else None


def symbolic_faces(scenario: Scenario) -> tuple[tuple[Face, tuple], ...]:
    """Every face of the scenario's dK (the paper's triangle or its footprint's) with the
    symbolic parts of hdot on it (:func:`viscert.models.lie.face_split`; on an edge of
    :func:`framed_index`, the face parametrised by phi and the polar parts on it)."""
    if scenario.footprint is None:
        return _symbolic_faces(scenario.law.kind, scenario.include_collision)
    return _footprint_faces(scenario.law.kind, scenario.footprint, scenario.collision_mode)
