"""``viscert tune`` for one formation (no ``--map``): tuned, re-certified gains."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from viscert.cli.region import box_from, scenario_from


def tune_json(result: Any) -> dict[str, Any]:
    """The ``--json`` form: k1, k2, margin, eps_r and the certificate of the chosen gains."""
    from viscert.invariance.certificate import SCHEMA_VERSION

    ultimate = result.ultimate
    return {
        "schema_version": SCHEMA_VERSION,
        "k1": result.k1,
        "k2": result.k2,
        "margin": result.margin,
        "eps_r": result.eps_r,
        "eps_r_paper": None if ultimate is None else ultimate.eps_r_paper,
        "ultimate_set": None
        if ultimate is None
        else {
            "verdict": ultimate.verdict.value,
            "phi_u": ultimate.phi_u,
            "e_u": ultimate.e_u,
            "reason": ultimate.reason,
        },
        "actuators": [
            {"name": f.name, "verdict": f.verdict.value, "margin": f.margin}
            for f in result.actuators
        ],
        "constraints": list(result.constraints),
        "limit_margin": result.limit_margin,
        "ultimate_fill": result.ultimate_fill,
        "program_margin": result.lp_margin,
        "rounds": result.rounds,
        "certificate": result.certificate.to_json(),
    }


def certified(result: Any) -> bool:
    from viscert.invariance.certificate import Verdict

    return result.certificate.verdict is Verdict.CERTIFIED and all(
        f.verdict is Verdict.CERTIFIED for f in result.actuators
    )


def report(result: Any) -> str:
    cert = result.certificate
    lines = [
        f"k1 = {result.k1:.6g}, k2 = {result.k2:.6g}",
        f"certificate: {cert.verdict.value}, proved margin {result.margin:.6g} ({cert.method})",
    ]
    for f in result.actuators:
        lines.append(f"actuator {f.name}: {f.verdict.value} (max {f.margin:+.4g} vs. the limit)")
    u = result.ultimate
    if u is not None:
        if u.eps_r is not None:
            lines.append(
                f"eps_r = {u.eps_r:.6g} m (certified |phi| <= {u.phi_u:.4g} rad, |r - r_d| <= "
                f"{u.e_u:.4g} m); the paper's |w_LM|/sqrt(k1 k2) = {u.eps_r_paper:.4g}"
            )
        else:
            lines.append(f"eps_r: not certified ({u.reason})")
    lines.append("tuned under: " + "; ".join(result.constraints))
    lines.append(
        f"margins kept: {result.limit_margin:.2g} (relative) from the actuator limits"
        f" (LIMIT_MARGIN); the target ultimate set fills {result.ultimate_fill:.0%} of the"
        " room inside K (ULTIMATE_FILL)"
    )
    return "\n".join(lines)


def plot_tuning(scenario: Any, result: Any, path: str, box: tuple[float, float]) -> None:
    """The region figure with the chosen gains and each tuning constraint's boundary."""
    from pathlib import Path

    from viscert.gains.region import gain_region
    from viscert.report.atomic_files import build_files
    from viscert.report.region_figure import plot_region

    grid: tuple[tuple[float, float, bool], ...] = ()
    title = f"tuned gains, law {scenario.law.kind.value}"
    if scenario.time.continuous:
        region = gain_region(scenario, k1_max=box[0], k2_max=box[1])
    else:  # the CT region and sampled-data proofs on a grid (not convex: no polygon)
        from viscert.cli.region import sampled_points, sampled_title
        from viscert.gains.sampled_region import sampled_region

        sampled = sampled_region(scenario, k1_max=box[0], k2_max=box[1])
        region, grid, title = sampled.continuous, sampled_points(sampled), sampled_title(scenario)
    limits = tuple(
        (name, polygon)
        for name, polygon in result.allowed
        if not name.startswith("visibility") and polygon
    )
    build_files(
        Path(path),
        lambda stem: plot_region(
            region,
            stem,
            title=title,
            chosen=(result.k1, result.k2),
            limits=limits,
            grid=grid,
        ),
    )


def _limit(flag: str, value: float | None) -> float | None:
    """An actuator limit flag: None (no limit) or finite in (0, MAX_ACTUATOR]."""
    from viscert.models.errors import ParameterError
    from viscert.models.map_format import MAX_ACTUATOR

    if value is not None and not (math.isfinite(value) and 0.0 < value <= MAX_ACTUATOR):
        raise ParameterError(flag, value, f"a finite number in (0, {MAX_ACTUATOR:g}]")
    return value


def run_scenario(args: argparse.Namespace) -> int:
    from viscert.cli.certify import StderrProgress
    from viscert.cli.output_paths import check_plot_stem
    from viscert.gains.tuning import tune
    from viscert.invariance.certificate import finite_json

    scenario = scenario_from(args, sampled_ok=True)
    k1_max, k2_max = box_from(args)
    u_FM = _limit("--u-fm", args.u_fm)
    w_FM = _limit("--w-fm", args.w_fm)
    if args.plot is not None:
        check_plot_stem("--plot", args.plot)
    from viscert.gains.sampled_tuning import tune_sampled

    # sampled control: gains certified for the time model (viscert.gains.sampled_tuning)
    tuner = tune if scenario.time.continuous else tune_sampled
    progress = None if args.json else StderrProgress(sys.stderr)
    try:
        result = tuner(
            scenario,
            k1_max=k1_max,
            k2_max=k2_max,
            u_FM=u_FM,
            w_FM=w_FM,
            progress=None if progress is None else (lambda stage: progress(stage)),
        )
    finally:
        if progress is not None:
            progress.close()
    text = json.dumps(finite_json(tune_json(result)), sort_keys=True, indent=2, allow_nan=False)
    if args.plot is not None:
        plot_tuning(scenario, result, args.plot, (k1_max, k2_max))
    sys.stdout.write((text if args.json else report(result)) + "\n")
    return 0 if certified(result) else 3
