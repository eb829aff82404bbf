"""The JSON form of a chain certificate (``viscert chain --json``); deterministic, no timings.

Keys (issue 14): ``links`` (index, leader bounds used, verdict, margin, failing face, proved
follower bounds handed down, gains), ``verdict``, ``max_certified_length``, and
``bound_growth``: the leader box of every link and its ratio to the previous one.
"""

from __future__ import annotations

from typing import Any

from viscert.convoy.chain import Chain, Link
from viscert.invariance.certificate import SCHEMA_VERSION, finite_json, scenario_json
from viscert.models.parameters import LeaderBounds


def leader_json(leader: LeaderBounds) -> dict[str, Any]:
    return {"u_LM": leader.u_LM, "w_LM": leader.w_LM, "forward_only": leader.forward_only}


def link_json(link: Link) -> dict[str, Any]:
    """One link; ``face`` names the first face not certified (None when all are)."""
    cert = link.certificate
    return {
        "index": link.index,
        "leader": link.index - 1,
        "follower": link.index,
        "leader_bounds": leader_json(link.leader),
        "verdict": link.verdict.value,
        "margin": None if cert is None else cert.margin,
        "method": None if cert is None else cert.method,
        "arithmetic": None if cert is None else cert.arithmetic,
        "face": link.failing_face(),
        "faces": [] if cert is None else [f.to_json() for f in cert.faces],
        "reason": link.reason,
        "gains": {
            "k1": None if link.gains is None else link.gains.k1,
            "k2": None if link.gains is None else link.gains.k2,
            "source": str(link.gains_source),
        },
        "handed_down": None if link.handed_down is None else link.handed_down.to_json(),
        "certificate_digest": None if cert is None else cert.digest(),
    }


def growth_json(chain: Chain) -> list[dict[str, Any]]:
    """Each link's leader box and its growth over the previous link's (None for link 1)."""
    out, previous = [], None
    for link in chain.links:
        u, w = link.leader.u_LM, link.leader.w_LM
        out.append(
            {
                "link": link.index,
                "u_LM": u,
                "w_LM": w,
                "u_ratio": None if previous is None else u / previous[0],
                "w_ratio": None if previous is None or previous[1] == 0 else w / previous[1],
            }
        )
        previous = (u, w)
    return out


def chain_json(chain: Chain) -> dict[str, Any]:
    """The whole chain: inputs (link 1's scenario), verdict, longest certified prefix, links."""
    first = chain.links[0].certificate
    inputs = scenario_json(first.scenario) if first is not None else None
    return finite_json(
        {
            "schema_version": SCHEMA_VERSION,
            "robots": chain.robots,
            "verdict": chain.verdict.value,
            "reason": chain.reason,
            "max_certified_length": chain.max_certified_length,
            "inputs": inputs,
            "links": [link_json(link) for link in chain.links],
            "bound_growth": growth_json(chain),
        }
    )
