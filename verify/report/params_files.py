"""The files of a mission plan: ``certified_params.json`` and its ROS 2 YAML twin.

Both are deterministic for the same plan: sorted keys, no timestamps, no paths, floats written
by ``repr`` (shortest round-trip form). The YAML is written by hand (no dependency) in the ROS 2
layout ``<node>: {ros__parameters: {...}}`` with flat values only: scalars and homogeneous
arrays; ``None`` values and empty arrays are left out (a ROS 2 parameter needs a type).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from viscert.mission.plan import MissionPlan, finite_or_none, plan_json

JSON_NAME = "certified_params.json"
YAML_NAME = "certified_params.yaml"
#: The ROS 2 node the parameter file is for.
ROS_NODE = "viscert_follower"


def dumps_json(data: Mapping[str, Any]) -> str:
    """Deterministic JSON text: sorted keys, two-space indent, final newline."""
    return json.dumps(data, sort_keys=True, indent=2, allow_nan=False) + "\n"


def ros_parameters(plan: MissionPlan) -> dict[str, Any]:
    """The flat parameters a follower node needs (scalars and homogeneous arrays)."""
    sc = plan.scenario
    corners = [t for t in plan.turns if t.R_L is not None]
    return {
        "certified": plan.verdict.value == "certified",
        "verdict": plan.verdict.value,
        "map_name": plan.map_name,
        "map_digest": plan.map_digest,
        "law": sc.law.kind.value,
        "gamma": float(sc.law.gamma),
        "k1": float(plan.k1),
        "k2": float(plan.k2),
        "r_d": float(sc.formation.r_d),
        "r_0": float(sc.formation.r_0),
        "alpha": float(sc.sensor.alpha),
        "L_s": float(sc.sensor.L_s),
        "u_LM": float(sc.leader.u_LM),
        "w_LM": float(sc.leader.w_LM),
        "eps_r": finite_or_none(plan.eps_r),
        "turn_index": [t.index for t in corners],
        "turn_R_L": [float(t.R_L) for t in corners if t.R_L is not None],
        "cell_names": [c.name for c in plan.cells],
        "cell_w_LM": [float(c.w_LM) for c in plan.cells],
        "cell_verdict": [c.verdict.value for c in plan.cells],
    }


def _yaml_scalar(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float) and math.isfinite(value):
        # "1e-05" is a string to YAML 1.1 readers: always give the mantissa a dot.
        mantissa, e, exponent = repr(value).partition("e")
        return (mantissa if "." in mantissa else mantissa + ".0") + e + exponent
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid double-quoted YAML scalar
    raise TypeError(f"not a ROS 2 parameter value: {value!r}")


def dumps_ros_yaml(params: Mapping[str, Any], *, node: str = ROS_NODE) -> str:
    """``node: ros__parameters: ...`` with sorted keys; None and [] are left out."""
    lines = [f"{node}:", "  ros__parameters:"]
    for key in sorted(params):
        value = params[key]
        if value is None or (isinstance(value, list) and not value):
            continue
        if isinstance(value, list):
            text = "[" + ", ".join(_yaml_scalar(v) for v in value) + "]"
        else:
            text = _yaml_scalar(value)
        lines.append(f"    {key}: {text}")
    return "\n".join(lines) + "\n"


def write_params(plan: MissionPlan, out_dir: str | Path) -> list[Path]:
    """Write both files into ``out_dir`` (created); return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    texts = {
        JSON_NAME: dumps_json(plan_json(plan)),
        YAML_NAME: dumps_ros_yaml(ros_parameters(plan)),
    }
    paths = []
    for name, text in texts.items():
        path = out / name
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths
