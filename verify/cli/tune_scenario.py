"""``viscert tune`` for one formation (no ``--map``): tuned, re-certified gains."""

from __future__ import annotations

import argparse
import json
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
    return "\n".join(lines)


def plot_tuning(scenario: Any, result: Any, path: str, box: tuple[float, float]) -> None:
    """The region figure with the chosen gains and each tuning constraint's boundary."""
    from pathlib import Path

    from viscert.gains.region import gain_region
    from viscert.report.region_figure import plot_region

    region = gain_region(scenario, k1_max=box[0], k2_max=box[1])
    boundaries = {
        name: list(polygon) + list(polygon[:1])
        for name, polygon in result.allowed
        if not name.startswith("visibility") and polygon
    }
    plot_region(
        region,
        Path(path),
        title=f"tuned gains, law {scenario.law.kind.value}",
        chosen=(result.k1, result.k2),
        extra_boundaries=boundaries,
    )


def run_scenario(args: argparse.Namespace) -> int:
    from viscert.cli.certify import StderrProgress
    from viscert.gains.tuning import tune

    scenario = scenario_from(args)
    k1_max, k2_max = box_from(args)
    progress = None if args.json else StderrProgress(sys.stderr)
    try:
        result = tune(
            scenario,
            k1_max=k1_max,
            k2_max=k2_max,
            u_FM=args.u_fm,
            w_FM=args.w_fm,
            progress=None if progress is None else (lambda stage: progress(stage)),
        )
    finally:
        if progress is not None:
            progress.close()
    if args.plot:
        plot_tuning(scenario, result, args.plot, (k1_max, k2_max))
    text = json.dumps(tune_json(result), sort_keys=True, indent=2)
    sys.stdout.write((text if args.json else report(result)) + "\n")
    return 0 if certified(result) else 3
