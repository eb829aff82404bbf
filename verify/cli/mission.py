"""The glue of ``viscert tune --map`` and ``viscert check-mission``: options in, files and text out.

The mission room (:mod:`viscert.mission.tune`) computes the plan; this module reads the
argparse values, loads the map, writes ``certified_params.*`` (and the report) and prints.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import cast

from viscert.cli.exit_codes import exit_code
from viscert.cli.output_paths import check_output_dir, check_output_file
from viscert.gains.region import DEFAULT_K1_MAX, DEFAULT_K2_MAX
from viscert.invariance.certificate import Verdict
from viscert.mission.convoy import convoy_mission
from viscert.mission.plan import MissionPlan, plan_json
from viscert.mission.tune import check_mission, tune_mission
from viscert.mission.turns import corners
from viscert.models.cellmap import CellMap
from viscert.models.errors import ParameterError
from viscert.models.map_format import MAX_MAP_NUMBER, check_follower_offset
from viscert.models.parameters import MAX_GAIN_PER_S, Gains

Progress = Callable[[str], None]


def _load(spec: str) -> tuple[CellMap, str]:
    """The map (``""``: the built-in one) and the sha256 digest of its file's bytes."""
    import hashlib

    from viscert.models.map_format import default_map, default_map_text, load_map_bytes

    if spec == "":
        data, cellmap = default_map_text().encode("utf-8"), default_map()
    else:
        cellmap, data = load_map_bytes(spec)  # ParameterError names an unreadable file
    return cellmap, "sha256:" + hashlib.sha256(data).hexdigest()


def _box(name: str, value: float | None, default: float) -> float:
    if value is None:
        return default
    if not (math.isfinite(value) and 0.0 < value <= MAX_GAIN_PER_S):
        raise ParameterError(name, value, f"a finite number in (0, {MAX_GAIN_PER_S:g}]")
    return float(value)


def _outputs(args: object) -> tuple[Path, Path | None]:
    """``--out`` and ``--report``, checked before any work (both may not exist yet)."""
    from viscert.report.params_files import JSON_NAME, YAML_NAME

    out = check_output_dir("--out", getattr(args, "out", None) or ".")
    for name in (JSON_NAME, YAML_NAME):  # e.g. a directory of that name would fail the rename
        check_output_file("--out", out / name)
    report = getattr(args, "report", None)
    return out, None if report is None else check_output_dir("--report", report)


def _map_overrides(args: object, cellmap: CellMap) -> CellMap:
    """The map with the scenario flags, --footprint and --u-fm/--w-fm given on the command
    line applied (``--footprint FILE`` replaces the map's ``follower.footprint_vertices_m``).

    A flag that applies overrides the map's value and is held to the same checks (the field
    table's range, then every map check); an absent flag leaves the map's value.
    """
    from viscert.cli.certify import build_scenario, given_flags, read_footprint
    from viscert.models.map_format import with_overrides
    from viscert.models.parameters import SCENARIO_FIELDS, user_value

    # check-mission's --k1/--k2 are lists (one value per convoy follower), passed as gains
    # of their own: not scenario flags here
    view = argparse.Namespace(
        **{k: v for k, v in vars(args).items() if not (k in ("k1", "k2") and isinstance(v, list))}
    )
    flags = given_flags(view)
    footprint_file = getattr(args, "footprint", None)
    scenario = None
    if flags or footprint_file is not None:
        model = cellmap.scenario.to_dict()
        values = {f.key: user_value(f.name, model[f.name]) for f in SCENARIO_FIELDS}
        # the map's footprint stays unless --footprint replaces it (to_dict leaves it out)
        footprint = cellmap.scenario.footprint
        if footprint_file is not None:
            footprint = read_footprint(footprint_file)
        scenario = build_scenario({**values, **flags, "footprint": footprint})
    return with_overrides(
        cellmap,
        scenario,
        u_FM=_actuator("--u-fm", getattr(args, "u_fm", None)),
        w_FM=_actuator("--w-fm", getattr(args, "w_fm", None)),
    )


def _continuous_convoy(cellmap: CellMap) -> None:
    """A convoy's links 2..N are certified in continuous time only: refuse a time model."""
    if cellmap.followers > 1 and not cellmap.scenario.time.continuous:
        raise ParameterError(
            "convoy.followers",
            cellmap.followers,
            "1 with a sampled follower (sample_period_s, latency_s or noise): the links of a"
            " convoy are certified in continuous time only",
        )


def _actuator(flag: str, value: float | None) -> float | None:
    if value is not None and not math.isfinite(value):
        raise ParameterError(flag, value, "a finite number > 0")
    return value


def run_map(args: object) -> int:
    """``viscert tune --map [FILE]``: certify, write the files, print; the exit status.

    Every input and output location is checked before the plan is computed; nothing is
    written when the input is bad (ParameterError propagates to :func:`viscert.cli.main.main`,
    which prints one line and exits 2).
    """
    k1_max = _box("--k1-max", getattr(args, "k1_max", None), DEFAULT_K1_MAX)
    k2_max = _box("--k2-max", getattr(args, "k2_max", None), DEFAULT_K2_MAX)
    offset = _offset_option(args)
    outputs = _outputs(args)
    cellmap, digest = _load(args.map)  # type: ignore[attr-defined]
    cellmap = _map_overrides(args, cellmap)
    _continuous_convoy(cellmap)
    check_follower_offset(cellmap, offset, "--follower-offset")
    plan = tune_mission(
        cellmap,
        follower_offset=offset,
        k1_max=k1_max,
        k2_max=k2_max,
        map_digest=digest,
        progress=_progress(args, "tune"),
    )
    plan = convoy_mission(
        cellmap, plan, tune=True, k_max=(k1_max, k2_max), progress=_progress(args, "tune")
    )
    return _emit(plan, cellmap, args, "tune", outputs)


def run_check(args: object) -> int:
    """``viscert check-mission``: certify the given gains and radii; same output as run_map."""
    k1s, k2s = _gain_lists(args)
    gains = Gains(k1s[0], k2s[0])  # ParameterError
    offset = _offset_option(args)
    outputs = _outputs(args)
    cellmap, digest = _load(args.map)  # type: ignore[attr-defined]
    cellmap = _map_overrides(args, cellmap)  # the time-model flags
    convoy_gains = _convoy_gains(k1s, k2s, cellmap.followers)
    _continuous_convoy(cellmap)
    check_follower_offset(cellmap, offset, "--follower-offset")
    radii = list(getattr(args, "R_L", []) or [])
    at = corners(cellmap)
    if len(radii) != len(at):
        raise ParameterError("--R-L", radii, f"one radius per corner ({len(at)} in this map)")
    for k, radius in enumerate(radii):  # before any progress line (the model checks it late)
        if not (math.isfinite(radius) and radius > 0.0):
            raise ParameterError(f"R_L[{k}]", radius, "a finite radius > 0 m")
    plan = check_mission(
        cellmap,
        gains=gains,
        R_L=dict(zip(at, radii, strict=True)),
        follower_offset=offset,
        map_digest=digest,
        progress=_progress(args, "check-mission"),
    )
    plan = convoy_mission(
        cellmap, plan, gains=convoy_gains, progress=_progress(args, "check-mission")
    )
    return _emit(plan, cellmap, args, "check-mission", outputs)


def _gain_lists(args: object) -> tuple[list[float], list[float]]:
    """``--k1``, ``--k2`` as lists (one value, or one per follower); ParameterError if absent."""
    out = []
    for flag in ("k1", "k2"):
        value = getattr(args, flag, None)
        values = value if isinstance(value, list) else [value]
        if not values:
            raise ParameterError(f"--{flag}", values, "a gain [1/s]")
        out.append(cast(list[float], values))
    return out[0], out[1]


def _convoy_gains(k1s: list[float], k2s: list[float], followers: int) -> list[Gains]:
    """The gains of followers 2..N: one value for every follower, or one per follower."""
    for flag, values in (("--k1", k1s), ("--k2", k2s)):
        if len(values) not in (1, followers):
            raise ParameterError(
                flag, values, f"one value, or one per follower ({followers} in this map)"
            )
    pick = [(k1s[min(i, len(k1s) - 1)], k2s[min(i, len(k2s) - 1)]) for i in range(followers)]
    return [Gains(a, b) for a, b in pick[1:]]  # ParameterError names a bad gain


def _offset_option(args: object) -> float | None:
    offset = getattr(args, "follower_offset", None)
    if offset is not None and not (math.isfinite(offset) and 0.0 <= offset <= MAX_MAP_NUMBER):
        raise ParameterError("--follower-offset", offset, "a finite number >= 0 [m]")
    return offset


def _progress(args: object, command: str) -> Progress | None:
    """Progress lines on stderr, none with --json."""
    import sys

    if getattr(args, "json", False):
        return None

    def say(message: str) -> None:
        sys.stderr.write(f"viscert {command}: {message}\n")

    return say


def _emit(
    plan: MissionPlan,
    cellmap: CellMap,
    args: object,
    command: str,
    outputs: tuple[Path, Path | None],
) -> int:
    """Write the report, then the parameter files; print the tables or JSON; the exit status.

    The report comes first: if drawing it fails, no ``certified_params.*`` claims a plan
    whose report is missing. Both are written atomically (:mod:`viscert.report.atomic_files`).
    """
    import sys

    from viscert.report.mission_report import text_tables, write_report
    from viscert.report.params_files import dumps_json, write_params

    out_dir, report_dir = outputs
    text = dumps_json(plan_json(plan)) if getattr(args, "json", False) else text_tables(plan)
    if report_dir is not None:
        write_report(plan, cellmap, report_dir)
    write_params(plan, out_dir)
    if plan.replay_problems and plan.verdict is Verdict.UNKNOWN:
        sys.stderr.write(f"viscert {command}: {plan.reason}\n")  # loud, even with --json
    sys.stdout.write(text)
    return exit_code(plan.verdict)
