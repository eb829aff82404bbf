"""The glue of ``viscert tune --map`` and ``viscert check-mission``: options in, files and text out.

The mission room (:mod:`viscert.mission.tune`) computes the plan; this module reads the
argparse values, loads the map, writes ``certified_params.*`` (and the report) and prints.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from viscert.cli.exit_codes import exit_code
from viscert.gains.region import DEFAULT_K1_MAX, DEFAULT_K2_MAX
from viscert.invariance.certificate import Verdict
from viscert.mission.plan import MissionPlan, plan_json
from viscert.mission.tune import check_mission, tune_mission
from viscert.mission.turns import corners
from viscert.models.cellmap import CellMap
from viscert.models.errors import ParameterError
from viscert.models.parameters import Gains

Progress = Callable[[str], None]


def _load(spec: str) -> tuple[CellMap, str]:
    """The map (``""``: the built-in one) and the sha256 digest of its file's bytes."""
    import hashlib
    from pathlib import Path

    from viscert.models.map_format import default_map, default_map_text, load_map

    if spec == "":
        data, cellmap = default_map_text().encode("utf-8"), default_map()
    else:
        cellmap = load_map(spec)  # ParameterError names an unreadable file
        data = Path(spec).read_bytes()
    return cellmap, "sha256:" + hashlib.sha256(data).hexdigest()


def _box(name: str, value: float | None, default: float) -> float:
    if value is None:
        return default
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(name, value, "a finite number > 0")
    return float(value)


def run_map(args: object) -> int:
    """``viscert tune --map [FILE]``: certify, write the files, print; the exit status.

    Nothing is written before the plan is known, nor when the input is bad (ParameterError
    propagates to :func:`viscert.cli.main.main`, which prints one line and exits 2).
    """
    k1_max = _box("--k1-max", getattr(args, "k1_max", None), DEFAULT_K1_MAX)
    k2_max = _box("--k2-max", getattr(args, "k2_max", None), DEFAULT_K2_MAX)
    offset = _offset_option(args)
    cellmap, digest = _load(args.map)  # type: ignore[attr-defined]
    plan = tune_mission(
        cellmap,
        follower_offset=offset,
        k1_max=k1_max,
        k2_max=k2_max,
        map_digest=digest,
        progress=_progress(args, "tune"),
    )
    return _emit(plan, cellmap, args, "tune")


def run_check(args: object) -> int:
    """``viscert check-mission``: certify the given gains and radii; same output as run_map."""
    gains = Gains(getattr(args, "k1", None), getattr(args, "k2", None))  # ParameterError
    offset = _offset_option(args)
    cellmap, digest = _load(args.map)  # type: ignore[attr-defined]
    radii = list(getattr(args, "R_L", []) or [])
    at = corners(cellmap)
    if len(radii) != len(at):
        raise ParameterError("--R-L", radii, f"one radius per corner ({len(at)} in this map)")
    plan = check_mission(
        cellmap,
        gains=gains,
        R_L=dict(zip(at, radii, strict=True)),
        follower_offset=offset,
        map_digest=digest,
        progress=_progress(args, "check-mission"),
    )
    return _emit(plan, cellmap, args, "check-mission")


def _offset_option(args: object) -> float | None:
    offset = getattr(args, "follower_offset", None)
    if offset is not None and not (math.isfinite(offset) and offset >= 0.0):
        raise ParameterError("--follower-offset", offset, "a finite number >= 0 [m]")
    return offset


def _progress(args: object, command: str) -> Progress | None:
    """Progress lines on stderr, none with --json."""
    import sys

    if getattr(args, "json", False):
        return None
    return lambda message: sys.stderr.write(f"viscert {command}: {message}\n")


def _emit(plan: MissionPlan, cellmap: CellMap, args: object, command: str) -> int:
    """Write the parameter files (and the report), print the tables or JSON; the exit status."""
    import sys

    from viscert.report.mission_report import text_tables, write_report
    from viscert.report.params_files import dumps_json, write_params

    write_params(plan, getattr(args, "out", "."))
    report_dir = getattr(args, "report", None)
    if report_dir:
        write_report(plan, cellmap, report_dir)
    if plan.replay_problems and plan.verdict is Verdict.UNKNOWN:
        sys.stderr.write(f"viscert {command}: {plan.reason}\n")  # loud, even with --json
    as_json = bool(getattr(args, "json", False))
    sys.stdout.write(dumps_json(plan_json(plan)) if as_json else text_tables(plan))
    return exit_code(plan.verdict)
