"""``viscert chain``: the compositional certificate of a convoy of N robots (issue 14).

The scenario options of ``viscert certify`` describe the formation, the law, the true leader
box and (without ``--tune``) the gains of every link; ``--n`` is the number of robots, leader
included. Exit 0 certified, 1 refuted (link 1), 3 unknown, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from viscert.cli.option_types import integer, number
from viscert.cli.scenario_options import add_scenario_options


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``chain`` with its options."""
    p = subparsers.add_parser(
        "chain",
        help="certify a convoy L -> F1 -> ... -> F_{N-1} link by link",
        description="Certify each link of a convoy with the leader bounds the previous link "
        "proves for its follower (|u_F|, |w_F| over its certified set). Exit 0 certified, "
        "1 refuted, 3 unknown, 2 bad input.",
    )
    add_scenario_options(p, gains=True, method=False)
    add = p.add_argument
    add("--n", type=integer("--n"), required=True, help="robots in the chain, leader included")
    add("--tune", action="store_true", help="tune the gains of every link for its leader box")
    add("--k1-max", type=number("--k1-max"), help="with --tune: largest k1 (default 20)")
    add("--k2-max", type=number("--k2-max"), help="with --tune: largest k2 (default 20)")
    add(
        "--max-boxes",
        type=integer("--max-boxes"),
        help="interval boxes per face of every proof (default 200000)",
    )
    p.set_defaults(run=run)


def check_options(args: argparse.Namespace) -> None:
    """Options that do not apply together are an error, not a silent no-op."""
    from viscert.models.errors import ParameterError

    if args.tune:
        for key in ("k1", "k2"):
            if getattr(args, key) is not None:
                raise ParameterError(f"--{key}", getattr(args, key), "no gains with --tune")
    else:
        for key in ("k1_max", "k2_max"):
            if getattr(args, key) is not None:
                flag = "--" + key.replace("_", "-")
                raise ParameterError(flag, getattr(args, key), f"{flag} only with --tune")


def table(data: dict[str, Any]) -> str:
    """The readable form: one line per link, then the verdict."""
    lines = [
        f"{'link':<5}{'u_LM':>11}{'w_LM':>11}{'fwd':>5}{'k1':>9}{'k2':>9}"
        f"{'verdict':>11}{'margin':>12}{'u_F max':>11}{'w_F max':>11}  face",
    ]

    def f(v: object) -> str:
        return f"{v:.4g}" if isinstance(v, float) else "-"

    for link in data["links"]:
        lb, g, down = link["leader_bounds"], link["gains"], link["handed_down"] or {}
        lines.append(
            f"{link['index']:<5}{f(lb['u_LM']):>11}{f(lb['w_LM']):>11}"
            f"{'y' if lb['forward_only'] else 'n':>5}{f(g['k1']):>9}{f(g['k2']):>9}"
            f"{link['verdict']:>11}{f(link['margin']):>12}{f(down.get('u_F_max')):>11}"
            f"{f(down.get('w_F_abs_max')):>11}  {link['face'] or ''}"
        )
    lines += [
        "",
        f"verdict:              {data['verdict']} ({data['reason']})",
        f"max_certified_length: {data['max_certified_length']} of {data['robots']} robots",
    ]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Validate, certify the chain, print (table or JSON); the verdict's exit code."""
    from viscert.cli.certify import StderrProgress, build_scenario, settings
    from viscert.cli.exit_codes import exit_code
    from viscert.cli.region import box_from
    from viscert.convoy import certify_chain, chain_json
    from viscert.convoy.chain import check_robots
    from viscert.models.errors import ParameterError

    check_options(args)
    try:
        n = check_robots(args.n)
    except ParameterError as err:
        raise ParameterError("--n", args.n, err.expected) from err
    values = settings(args)  # defaults, --config, flags (max_boxes checked there)
    scenario = _noise_free(build_scenario(values))
    box = box_from(args)
    max_boxes = int(values["max_boxes"])
    progress = None if args.json else StderrProgress(sys.stderr)
    try:
        chain = certify_chain(
            scenario,
            n,
            tune=args.tune,
            k_max=box,
            max_boxes=max_boxes,
            progress=None if progress is None else (lambda msg: progress(msg)),
        )
    finally:
        if progress is not None:
            progress.close()
    data = chain_json(chain)
    text = json.dumps(data, sort_keys=True, indent=2, allow_nan=False) if args.json else table(data)
    sys.stdout.write(text + "\n")
    return exit_code(chain.verdict)


def _noise_free(scenario: Any) -> Any:
    """``scenario`` unless it has measurement noise: ParameterError naming the noise field.

    The bounds handed down the chain are F's inputs proved over K; a noisy follower applies
    the law at measured states outside K, which those bounds do not cover (a sampled,
    delayed but exact follower holds the law at a state of K, and is covered).
    """
    from viscert.models.errors import ParameterError
    from viscert.models.parameters import FIELDS, user_value

    for name in ("range_noise", "bearing_noise"):
        value = getattr(scenario.time, name)
        if value != 0.0:
            expected = (
                "0 with chain (the input bounds handed down are proved over K, not over "
                "the noisy measured states)"
            )
            raise ParameterError(FIELDS[name].key, user_value(name, value), expected)
    return scenario
