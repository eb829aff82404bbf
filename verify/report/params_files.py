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
from viscert.models.parameters import SCENARIO_FIELDS, TIME_FIELDS
from viscert.report.atomic_files import write_texts

JSON_NAME = "certified_params.json"
YAML_NAME = "certified_params.yaml"
#: The ROS 2 node the parameter file is for.
ROS_NODE = "viscert_follower"


def dumps_json(data: Mapping[str, Any]) -> str:
    """Deterministic JSON text: sorted keys, two-space indent, final newline."""
    return json.dumps(data, sort_keys=True, indent=2, allow_nan=False) + "\n"


def ros_parameters(plan: MissionPlan) -> dict[str, Any]:
    """The flat parameters a follower node needs (scalars and homogeneous arrays)."""
    corners = [t for t in plan.turns if t.R_L is not None]
    # The numeric scenario fields of the table (radians), but the plan's gains, not the
    # scenario's: the plan chose them.
    scenario = {
        f.name: float(value)  # type: ignore[arg-type]
        for f, value in zip(SCENARIO_FIELDS, plan.scenario.to_dict().values(), strict=True)
        if f.kind is float and f.name not in ("k1", "k2", *TIME_FIELDS)
    }
    # A camera footprint replaces (alpha, L_s) as K: its vertices as two flat arrays (a ROS 2
    # parameter cannot be a list of pairs); empty, so left out, for the paper's triangle.
    vertices = () if plan.scenario.footprint is None else plan.scenario.footprint.vertices
    out = {
        "certified": plan.verdict.value == "certified",
        "verdict": plan.verdict.value,
        "map_name": plan.map_name,
        "map_digest": plan.map_digest,
        "law": plan.scenario.law.kind.value,
        **scenario,
        **control_timing(plan),
        "k1": float(plan.k1),
        "k2": float(plan.k2),
        "eps_r": finite_or_none(plan.eps_r),
        "turn_index": [t.index for t in corners],
        "turn_R_L": [float(t.R_L) for t in corners if t.R_L is not None],
        "cell_names": [c.name for c in plan.cells],
        "cell_w_LM": [float(c.w_LM) for c in plan.cells],
        "cell_verdict": [c.verdict.value for c in plan.cells],
        "footprint_x_m": [float(x) for x, _ in vertices],
        "footprint_y_m": [float(y) for _, y in vertices],
    }
    if plan.convoy is not None:  # per follower 1..N, in order (a two-robot plan: unchanged)
        gains = [link.gains for link in plan.convoy.links]
        out["convoy_followers"] = plan.convoy.followers
        if all(g is not None for g in gains):  # a link without gains: no arrays (no NaN)
            out["convoy_k1"] = [float(g.k1) for g in gains if g is not None]
            out["convoy_k2"] = [float(g.k2) for g in gains if g is not None]
    return out


def control_timing(plan: MissionPlan) -> dict[str, float]:
    """The time model the certificate assumes, with units in the keys (issue 11).

    The follower node must sample at ``sample_period_s`` (0: continuously), apply each
    command at most ``latency_s`` after its measurement and measure within ``range_noise_m``
    and ``bearing_noise_rad``: a robot that runs slower, later or noisier is not covered.
    """
    t = plan.scenario.time
    return {
        "sample_period_s": float(t.sample_period),
        "latency_s": float(t.latency),
        "range_noise_m": float(t.range_noise),
        "bearing_noise_rad": float(t.bearing_noise),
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
        return yaml_string(value)
    raise TypeError(f"not a ROS 2 parameter value: {value!r}")


def yaml_string(text: str) -> str:
    """``text`` as an ASCII double-quoted YAML scalar that libyaml reads back exactly.

    json.dumps writes an emoji as a UTF-16 surrogate pair (``\\ud83d\\ude00``), which YAML
    rejects; here every non-printable or non-ASCII character is ``\\xXX``, ``\\uXXXX`` or
    ``\\UXXXXXXXX`` (YAML 1.1 and 1.2 double-quoted escapes).
    """
    out = ['"']
    for char in text:
        code = ord(char)
        if char in ('"', "\\"):
            out.append("\\" + char)
        elif 0x20 <= code < 0x7F:
            out.append(char)
        elif code <= 0xFF:
            out.append(f"\\x{code:02x}")
        elif code <= 0xFFFF:
            out.append(f"\\u{code:04x}")
        else:
            out.append(f"\\U{code:08x}")
    out.append('"')
    return "".join(out)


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
    """Write both files into ``out_dir`` (created) as one atomic pair; return their paths.

    Both texts are built first (a non-finite value fails here, before any file), then both
    temporaries are written, then both renamed: never a new JSON beside an old YAML.
    """
    out = Path(out_dir)
    texts = {
        out / JSON_NAME: dumps_json(plan_json(plan)),
        out / YAML_NAME: dumps_ros_yaml(ros_parameters(plan)),
    }
    return write_texts(texts)
