"""``viscert sweep SPEC.toml``: one question at every point of a design space, on Dask.

Without ``--scheduler`` an embedded local cluster of ``--workers`` processes runs the points;
with ``--scheduler tcp://HOST:PORT`` an existing cluster does. The table (CSV, one row per
point) goes to ``--out`` (written atomically as it grows; a second run skips the points
already there) or to stdout; ``--json`` prints the rows as JSON; ``--plot FILE`` draws the
atlas into FILE.png and FILE.svg. Exit 0 when every point has its answer (whatever the
verdicts), 3 when a point failed (its row is ``unknown`` with the error), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from viscert.cli.exit_codes import ExitCode
from viscert.cli.option_types import integer

#: Width of the progress bar [characters].
BAR_WIDTH = 24


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "sweep",
        help="answer certify, region or envelope at every point of a SPEC's axes (Dask)",
        description="Run the SPEC's question at every point of the product of its axes on "
        "Dask distributed: an embedded local cluster, or --scheduler ADDRESS. Exit 0 when "
        "every point has its answer, 3 when a point failed (recorded as unknown), 2 on bad "
        "input.",
    )
    add = p.add_argument
    add("spec", metavar="SPEC.toml", help="the axes, fixed values and question (TOML)")
    add("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://HOST:PORT")
    add(
        "--workers",
        type=integer("--workers"),
        help="worker processes of the embedded cluster (default: the number of CPUs)",
    )
    add("--out", metavar="FILE", help="the CSV table; points already in it are skipped")
    add("--plot", metavar="FILE", help="draw the atlas into FILE.png and FILE.svg")
    add("--json", action="store_true", help="print the rows as one JSON object on stdout")
    p.set_defaults(run=run)


class BarProgress:
    """A progress bar on stderr (via :class:`viscert.cli.certify.StderrProgress`'s pacing)."""

    def __init__(self) -> None:
        from viscert.cli.certify import StderrProgress

        self.lines = StderrProgress(sys.stderr)

    def __call__(self, done: int, total: int) -> None:
        filled = BAR_WIDTH * done // max(total, 1)
        bar = "#" * filled + "-" * (BAR_WIDTH - filled)
        self.lines(f"sweep [{bar}] {done}/{total} points")

    def close(self) -> None:
        self.lines.close()


def _workers(args: argparse.Namespace) -> int:
    from viscert.models.errors import ParameterError
    from viscert.sweep.cluster import check_scheduler, check_workers

    if args.scheduler is not None:
        check_scheduler(args.scheduler)
        if args.workers is not None:
            raise ParameterError(
                "--workers", args.workers, "no --workers with --scheduler (its cluster has them)"
            )
        return 0
    return check_workers(os.cpu_count() or 1 if args.workers is None else args.workers)


def run(args: argparse.Namespace) -> int:
    """Validate everything (SPEC, cluster options, --out and its rows, --plot), then sweep."""
    from viscert.cli.output_paths import check_output_file, check_plot_stem
    from viscert.sweep import read_spec, run_sweep
    from viscert.sweep.cluster import sweep_client
    from viscert.sweep.runner import split
    from viscert.sweep.table import columns, csv_text, read_rows

    spec = read_spec(args.spec)
    workers = _workers(args)
    out = None if args.out is None else check_output_file("--out", args.out)
    # a table of another SPEC is refused before any work
    _, todo = split(spec, read_rows(out, spec) if out is not None else {})
    if args.plot is not None:
        check_plot_stem("--plot", args.plot)
    progress = BarProgress()
    try:
        if not todo:  # every point is in --out already: no cluster to start
            result = run_sweep(spec, None, out=out, progress=progress)
        else:
            with sweep_client(args.scheduler, workers) as client:
                result = run_sweep(spec, client, out=out, progress=progress)
    finally:
        progress.close()
    if args.plot is not None:
        from viscert.report.atomic_files import build_files
        from viscert.sweep.atlas import plot_atlas

        build_files(Path(args.plot), lambda stem: plot_atlas(spec, result.rows, stem))
    if args.json:
        sys.stdout.write(json.dumps(_json(spec, result, columns(spec)), indent=2) + "\n")
    elif out is None:
        sys.stdout.write(csv_text(spec, result.rows))
    else:
        sys.stdout.write(_summary(result, out) + "\n")
    return ExitCode.UNKNOWN if result.failed else ExitCode.OK


def _json(spec: Any, result: Any, names: tuple[str, ...]) -> dict[str, Any]:
    from viscert.invariance.certificate import SCHEMA_VERSION

    return {
        "schema_version": SCHEMA_VERSION,
        "question": spec.question.name,
        "spec_digest": spec.digest(),
        "columns": list(names),
        "rows": [dict(row) for row in result.rows],
        "points": len(result.rows),
        "computed": result.computed,
        "skipped": result.skipped,
        "failed": result.failed,
    }


def _summary(result: Any, out: Path) -> str:
    verdicts = Counter(row["verdict"] for row in result.rows)
    counts = ", ".join(f"{verdicts[v]} {v}" for v in sorted(verdicts))
    return (
        f"sweep: {len(result.rows)} points ({result.computed} computed, {result.skipped} "
        f"already in {out}, {result.failed} failed): {counts} -> {out}"
    )
