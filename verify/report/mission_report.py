"""Tables and the Markdown report of ``viscert tune --map`` (one source for both).

:func:`plan_tables` gives the per-turn and per-cell rows; :func:`text_tables` lays them out
for a terminal, :func:`write_report` as Markdown with the Fig. 6/7 figures
(:mod:`viscert.report.figures`) and the worst cell's gain region
(:mod:`viscert.report.region_figure`).
matplotlib is imported only by those modules, inside the functions.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, cast

if TYPE_CHECKING:
    from collections.abc import Mapping

    from viscert.mission.tune import MissionPlan
    from viscert.models.cellmap import CellMap

REPORT_NAME = "report.md"
REGION_STEM = "gain_region"
OFFSET_STEM = "follower_offset"
Table = tuple[tuple[str, ...], list[tuple[str, ...]]]


def _f(value: float | None, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}g}"


def plan_tables(plan: MissionPlan) -> tuple[Table, Table]:
    """(turn table, cell table): header and rows of strings."""
    from viscert.mission.tune import LEADER_MARGIN

    turn_head = (
        "turn",
        "cells",
        "side",
        "Y [m]",
        "Y from",
        "Y proved",
        "replay |y_F|",
        "R_Fw",
        "R_L_min",
        "R_L_max",
        "R_L",
        "paper (19)",
        "verdict",
    )
    turns = []
    for t in plan.turns:
        iv = t.interval
        paper = f"[{_f(iv.R_L_min_paper)}, {_f(iv.R_L_max_paper)}]"
        verdict = (
            "feasible" if t.feasible else (f"infeasible (Y <= {_f(iv.feasible_offset)} would do)")
        )
        turns.append(
            (
                str(t.index),
                f"{t.from_cell} -> {t.to_cell}",
                t.side,
                _f(iv.geometry.offset),
                t.offset_source,
                _f(t.proved_offset),
                _f(t.replay_offset),
                _f(iv.R_Fw),
                _f(iv.R_L_min),
                _f(iv.R_L_max),
                _f(t.R_L),
                paper,
                verdict,
            )
        )
    cell_head = (
        "cell",
        "u_LM",
        "w_LM",
        "w_LM from",
        "k2_min",
        "k1_min at k2",
        "k1",
        "k2",
        "margin",
        "verdict",
    )
    cells = []
    for c in plan.cells:
        src = c.w_sources
        if "field_proved" in src:
            parts = [f"(17) proved {_f(src['field_proved'])} (sampled {_f(src['field_sampled'])})"]
        else:
            parts = [f"(17) {_f(src['field_sampled'])} x {LEADER_MARGIN:g} (sampled)"]
        parts += [
            f"{k.replace('_', ' ')} {_f(v)}"
            for k, v in src.items()
            if k not in ("field_sampled", "field_bound", "field_proved")
        ]
        region = c.region
        cells.append(
            (
                c.name,
                _f(c.u_LM),
                _f(c.w_LM),
                ", ".join(parts),
                _f(region.k2_min if region else None),
                _f(region.k1_min if region else None),
                _f(plan.k1),
                _f(plan.k2),
                _f(c.certificate.margin),
                c.verdict.value,
            )
        )
    return (turn_head, turns), (cell_head, cells)


def _fixed(table: Table) -> list[str]:
    head, rows = table
    widths = [max(len(r[i]) for r in (head, *rows)) for i in range(len(head))]
    line = lambda r: "  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)).rstrip()  # noqa: E731
    return [line(head), line(tuple("-" * w for w in widths)), *(line(r) for r in rows)]


def _markdown(table: Table) -> list[str]:
    head, rows = table
    row = lambda r: "| " + " | ".join(v.replace("|", "/") for v in r) + " |"  # noqa: E731
    return [row(head), "|" + "---|" * len(head), *(row(r) for r in rows)]


def _tube_lines(plan: MissionPlan) -> list[str]:
    c = plan.clearance
    if c is None:
        return []
    return [
        f"tubes ({c.verdict.value}): wall clearance >= {_f(c.leader_clearance)} m (L),"
        f" {_f(c.follower_clearance)} m (F); line of sight clear by >= {_f(c.sight_clearance)}"
        f" m; max h_k <= {_f(c.h_max)}; up to t = {_f(c.until)} s"
    ]


def proof_table(plan: MissionPlan) -> Table:
    """Every proof behind the plan verdict: name, status, what it showed."""
    return ("proof", "status", "detail"), [(p.name, p.status, p.detail) for p in plan.proofs]


def _margin_lines(plan: MissionPlan) -> list[str]:
    from viscert.gains.tuning import ULTIMATE_FILL

    if plan.limit_margin is None:
        return []
    return [
        f"limits: the tuned gains keep a relative margin of {plan.limit_margin:.2g} from the"
        f" actuator limits they are proved against (LIMIT_MARGIN); the target ultimate set"
        f" fills {ULTIMATE_FILL:.0%} of the room inside K (ULTIMATE_FILL)"
    ]


def _footprint_lines(plan: MissionPlan) -> list[str]:
    """The camera footprint K is certified for, when it is not the paper's triangle."""
    footprint = plan.scenario.footprint
    if footprint is None:
        return []
    return [
        f"footprint: {footprint.to_json()} (F's camera frame, m): K of every cell, the start"
        " check, the replay and the tubes (h_k: metres outside its edges)"
    ]


def summary_lines(plan: MissionPlan) -> list[str]:
    """The plan verdict, the gains, eps_r and the replay, one fact a line."""
    rep = cast("Mapping[str, float]", plan.replay)  # the numeric entries (MissionTrace.summary)
    eps = _f(plan.eps_r) if plan.eps_r is not None else f"not certified ({plan.eps_r_reason})"
    lines = [
        f"map '{plan.map_name}' ({plan.map_digest})",
        f"plan: {plan.verdict.value.upper()} -- {plan.reason}",
        f"gains (law {plan.scenario.law.kind.value}): k1 = {plan.k1:.6g}, k2 = {plan.k2:.6g};"
        f" worst cell w_LM = {plan.scenario.leader.w_LM:.4g} rad/s; weakest cell's margin"
        f" {_f(plan.margin)}",
        f"eps_r: {eps}",
        *_footprint_lines(plan),
        *_margin_lines(plan),
        *_tube_lines(plan),
        f"replay: max h_k = {_f(rep['max_h'])}, wall clearance {_f(rep['min_wall_clearance'])} m,"
        f" separation {_f(rep['min_separation'])} m, occluded {rep['occluded']},"
        f" goal reached {rep['reached_goal']}, {_f(rep['duration'])} s",
        f"replay actuators: max |u_F| = {_f(rep['max_follower_speed'])} m/s (u_FM ="
        f" {_f(plan.u_FM)}), max |w_F| = {_f(rep['max_follower_turn_rate'])} rad/s (w_FM ="
        f" {_f(plan.w_FM)})",
    ]
    lines += [f"REPLAY CONTRADICTS THE PLAN: {p}" for p in plan.replay_problems]
    return lines


def text_tables(plan: MissionPlan) -> str:
    """What ``viscert tune --map`` prints: the turn table, the cell table, the summary."""
    turns, cells = plan_tables(plan)
    out = ["turns"] + (_fixed(turns) if turns[1] else ["(no corner)"]) + [""]
    out += ["cells", *_fixed(cells), ""]
    if plan.proofs:
        out += ["proofs (the plan is certified only if none is unknown or refuted)"]
        out += [*_fixed(proof_table(plan)), ""]
    out += summary_lines(plan)
    if plan.convoy is not None:  # a two-robot plan prints exactly what it printed before
        from viscert.report.convoy_report import link_table, turn_table
        from viscert.report.convoy_report import summary_lines as convoy_lines

        out += [
            "",
            "convoy links (link i: follower i behind robot i-1)",
            *_fixed(link_table(plan.convoy)),
        ]
        if plan.convoy.turns:
            out += [
                "",
                "convoy turns (trailer model per follower)",
                *_fixed(turn_table(plan.convoy)),
            ]
        out += ["", *convoy_lines(plan.convoy)]
    return "\n".join(out) + "\n"


ASSUMPTIONS = """\
- Leader speed: u_L = const of the map <= u_LM (17a); u_LM is the map's (the follower law
  (12a) uses it). Leader turn rate per cell: the largest of the (17) rate over the
  *proved* leader tube of the cell's field phase (viscert.mission.leader_tube: the leader's plan
  enclosed by box tubes, phase by phase; "field proved"), u_L / R_L of each corner arc
  touching the cell (exact) and the lambda_1 point turn at the map's w_LM before the exit
  face (exact). Only if the leader tube fails: the (17) rate sampled every {dt} s along the
  plan times {margin} (a stated margin, not a proof; the verdict says so).
- One gain pair for all cells: tuned for the worst cell (a larger leader box only shrinks
  the safe gain set), then certified per cell with the interval method.
- R_L: the midpoint of the sound interval of viscert.models.turning for the follower offset bound Y
  shown, with L starting its arc r_0 + EXIT_CAPTURE before the face of the inflated next cell
  (the hand-over of viscert.models.leader_plan). "proved (reachability)": Y is the bound of a box
  tube of the closed loop from the start poses (viscert.mission.follower_tube) with the leader's
  inputs per 0.2 s window from the leader tube. "assumed (map)" / "assumed
  (--follower-offset)": Y is a stated ASSUMPTION, not proved; the plan is certified under it
  only. Either way the replay's |y_F(t*)| (shown, measured) must not exceed it.
  "anywhere in the cell": Y = w/2.
- The turn model is the paper's trailer model (F at r_d behind L, on the circle of C).
- Actuator limits u_FM, w_FM of the map: the gains are tuned for them over K (worst cell);
  the replay's max |u_F|, |w_F| are checked against them.
"""


def write_report(plan: MissionPlan, cellmap: CellMap, out_dir: str | Path) -> list[Path]:
    """``report.md`` with the tables, the summary and the figures; returns the paths written.

    Built whole in a temporary directory, then renamed into ``out_dir``
    (:func:`viscert.report.atomic_files.build_directory`): an interrupt or a failure leaves no
    half-written report and no empty folder.
    """
    from viscert.report.atomic_files import build_directory

    return build_directory(Path(out_dir), lambda tmp: _write_report(plan, cellmap, tmp))


def _convoy_markdown(
    plan: MissionPlan, cellmap: CellMap, out: Path, written: list[Path]
) -> list[str]:
    """The convoy section: links, turns, Fig. 6 with N robots, every link's constraints."""
    from viscert.report.convoy_report import (
        CONSTRAINTS_STEM,
        PATHS_STEM,
        convoy_figures,
        link_table,
        turn_table,
    )
    from viscert.report.convoy_report import summary_lines as convoy_lines

    assert plan.convoy is not None
    written += convoy_figures(plan, cellmap, out)
    md = ["## Convoy", "", *[f"- {line}" for line in convoy_lines(plan.convoy)], ""]
    md += [
        "### Links (link i: follower i behind robot i-1)",
        "",
        *_markdown(link_table(plan.convoy)),
    ]
    if plan.convoy.turns:
        md += [
            "",
            "### Turns (trailer model per follower)",
            "",
            *_markdown(turn_table(plan.convoy)),
        ]
    md += [
        "",
        f"![convoy paths]({PATHS_STEM}.png)",
        "",
        f"![convoy constraints]({CONSTRAINTS_STEM}.png)",
        "",
    ]
    return md


def _write_report(plan: MissionPlan, cellmap: CellMap, out: Path) -> list[Path]:
    from viscert.mission.tune import LEADER_MARGIN, SAMPLE_DT
    from viscert.report.figures import mission_figures, plot_offset
    from viscert.report.region_figure import plot_region

    written = mission_figures(plan.trace, cellmap, plan.scenario, out)
    if plan.offset_tube is not None and plan.turns:
        written += plot_offset(plan, out, stem=OFFSET_STEM)
    worst = max(plan.cells, key=lambda c: c.w_LM)
    if worst.region is not None and not worst.region.empty:
        written += plot_region(
            worst.region,
            out / REGION_STEM,
            chosen=(plan.k1, plan.k2),
            title=f"gain region of cell '{worst.name}' (w_LM = {worst.w_LM:.3g} rad/s)",
            limits=plan.limits,
        )
    turns, cells = plan_tables(plan)
    md = [f"# Mission certificate: {plan.map_name}", ""]
    md += [f"- {line}" for line in summary_lines(plan)] + ["", "## Turns (18)-(19)", ""]
    md += _markdown(turns) if turns[1] else ["No corner in this plan."]
    md += ["", "## Cells", "", *_markdown(cells), ""]
    if plan.proofs:
        md += ["## Proofs", "", "The plan is certified only if no proof is unknown or refuted.", ""]
        md += [*_markdown(proof_table(plan)), ""]
    md += ["## Assumptions", ""]
    md += [ASSUMPTIONS.format(dt=SAMPLE_DT, margin=LEADER_MARGIN)]
    md += [
        "## Replay (Fig. 6, Fig. 7)",
        "",
        "![paths](mission_paths.png)",
        "",
        "![constraints](mission_constraints.png)",
        "",
    ]
    if any(p.stem == OFFSET_STEM for p in written):
        md += [
            "## Follower offset: proved tube and replay",
            "",
            f"![offset]({OFFSET_STEM}.png)",
            "",
        ]
    if any(p.stem == REGION_STEM for p in written):
        md += [
            f"## Gain region of the worst cell '{worst.name}'",
            "",
            f"![gain region]({REGION_STEM}.png)",
            "",
        ]
    if plan.convoy is not None:
        md += _convoy_markdown(plan, cellmap, out, written)
    md += ["## Replay events", ""] + [f"- {e}" for e in plan.trace.events] + [""]
    report = out / REPORT_NAME
    report.write_text("\n".join(md), encoding="utf-8")
    return [report, *written]
