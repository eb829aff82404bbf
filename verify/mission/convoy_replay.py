"""The replay of a whole convoy behind the mission replay of L and F1 (issue 14).

L and F1 come from :func:`viscert.mission.simulation.simulate_mission` (the event-driven
integrator of today's mission). Followers 2..N are integrated behind them in the map frame as
unicycles (1), each running the follower law (12) of its link on its own measurement of its
predecessor, with the link's leader box of the cell L is in (the box the link was certified
for; the law's feed-forward u_LM is that box's) and, for the feed-forward law, its
predecessor's actual inputs. The integrator is explicit Euler with steps of at most
``REPLAY_DT`` (F1's pose interpolated linearly between its samples): the law switches sign
terms, and a fixed small step crosses them without an event search. This is a witness of
the closed loop, never a proof.

Checked at every sample: h_k <= 0 of every link, the wall clearance of every robot, the sight
line of every link through the un-inflated cells, the separation of every pair of robots
(non-consecutive pairs too), and the actuator limits of followers 2..N.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence

import numpy as np
from viscert.mission.convoy_plan import ConvoyLink, ConvoyReplay, FloatArray
from viscert.mission.simulation import MissionTrace
from viscert.models.cellmap import CellMap
from viscert.models.numeric import constraint_values, follower_inputs, leader_frame, scenario_vector
from viscert.models.parameters import Scenario

#: Largest Euler step [s] of the followers 2..N (gains up to 20 1/s: k dt <= 0.05).
REPLAY_DT = 2.5e-3
#: Relative slack on the actuator limits (float noise only), as in the mission replay.
LIMIT_RTOL = 1e-9


def _phases(cellmap: CellMap, leader: FloatArray) -> list[int]:
    """Per sample: the index of the cell of the sequence L is in (it only moves forward)."""
    cells, phase, out = cellmap.plan_cells, 0, []
    for x, y in leader[:, :2]:
        while phase + 1 < len(cells) and bool(cells[phase + 1].contains(x, y)):
            phase += 1
        out.append(phase)
    return out


def _link_scenarios(links: Sequence[ConvoyLink], base: Scenario) -> list[list[Scenario]] | str:
    """Per follower 2..N and cell: the scenario of its law, or why it cannot be replayed."""
    out = []
    for link in links[1:]:
        row = []
        for c in link.cells:
            if c.leader is None or link.gains is None:
                return f"follower {link.index} has no leader box in cell '{c.name}'"
            row.append(dataclasses.replace(base, leader=c.leader, gains=link.gains))
        out.append(row)
    return out


def replay_convoy(
    cellmap: CellMap, trace: MissionTrace, links: Sequence[ConvoyLink]
) -> ConvoyReplay:
    """Integrate followers 2..N behind the mission replay ``trace`` and check them."""
    base = cellmap.scenario
    scenarios = _link_scenarios(links, base)
    t = trace.t
    poses: list[FloatArray] = [trace.leader, trace.follower]
    inputs: list[FloatArray] = [trace.leader_inputs, trace.follower_inputs]
    note = "followers 2..N integrated by explicit Euler (a witness, not a proof)"
    if isinstance(scenarios, str):
        replay = _checks(cellmap, t, poses, inputs, [], note)
        problem = f"followers 2..N not replayed: {scenarios}"
        return dataclasses.replace(replay, problems=(*replay.problems, problem))
    phases = _phases(cellmap, trace.leader)
    vectors = [[scenario_vector(sc) for sc in row] for row in scenarios]
    laws = [follower_inputs(row[0].law.kind) for row in scenarios]
    frame = leader_frame()
    n_extra = len(scenarios)
    states = [np.array([p.x, p.y, p.theta]) for p in cellmap.convoy_starts]
    rows = [[s.copy()] for s in states]
    commands: list[list[tuple[float, float]]] = [[] for _ in range(n_extra)]
    for k in range(len(t)):
        last = k == len(t) - 1
        dt_all = 0.0 if last else float(t[k + 1] - t[k])
        steps = max(1, math.ceil(dt_all / REPLAY_DT))
        h = dt_all / steps
        for s in range(steps):
            frac = s / steps
            ahead = (1 - frac) * trace.follower[k] + frac * trace.follower[min(k + 1, len(t) - 1)]
            ahead_input = tuple(trace.follower_inputs[k])
            new = []
            for i in range(n_extra):
                x, y, beta = frame(*ahead, *states[i])
                beta = math.remainder(float(beta), 2 * math.pi)
                u, w = laws[i](float(x), float(y), beta, *ahead_input, *vectors[i][phases[k]])
                u, w = float(u), float(w)
                if s == 0:
                    commands[i].append((u, w))
                new.append((u, w))
                ahead, ahead_input = states[i], (u, w)
            if last:
                break
            for i, (u, w) in enumerate(new):
                x, y, th = states[i]
                states[i] = np.array(
                    [x + h * u * math.cos(th), y + h * u * math.sin(th), th + h * w]
                )
        if not last:
            for i in range(n_extra):
                rows[i].append(states[i].copy())
    poses += [np.array(r) for r in rows]
    inputs += [np.array(c) for c in commands]
    return _checks(cellmap, t, poses, inputs, vectors, note, phases)


def _checks(
    cellmap: CellMap,
    t: FloatArray,
    poses: list[FloatArray],
    inputs: list[FloatArray],
    vectors: list[list[tuple[float, ...]]],
    note: str,
    phases: list[int] | None = None,
) -> ConvoyReplay:
    """h_k of every link, walls, sight, pairwise separation and limits over the samples."""
    frame, h = leader_frame(), constraint_values()
    problems: list[str] = []
    max_h, occluded = [], []
    for i in range(1, len(poses)):
        a, b = poses[i - 1], poses[i]
        x, y, beta = frame(*a.T, *b.T)
        beta = np.remainder(beta + np.pi, 2 * np.pi) - np.pi
        if i == 1 or phases is None:
            values = np.stack(h(x, y, beta, *scenario_vector(cellmap.scenario)))
        else:  # the constraints depend on the sensor and r_0 only: the same for every cell
            values = np.stack(h(x, y, beta, *vectors[i - 2][0]))
        worst = float(values.max())
        max_h.append(worst)
        if worst > 0.0:
            at = float(t[int(np.argmax(values.max(axis=0)))])
            problems.append(f"link {i}: max h_k = {worst:.4g} > 0 at t = {at:.3f} s")
        blocked = cellmap.line_of_sight_blocked(b[:, 0], b[:, 1], a[:, 0], a[:, 1])
        occluded.append(bool(blocked.any()))
        if blocked.any():
            at = float(t[int(np.argmax(blocked))])
            problems.append(f"link {i}: the sight line crosses a wall at t = {at:.3f} s")
    walls = []
    for i, p in enumerate(poses):
        c = float(np.min(cellmap.clearance(p[:, 0], p[:, 1])))
        walls.append(c)
        if i >= 2 and c < 0.0:
            problems.append(f"follower {i}: wall clearance {c:.4g} m < 0 (collision)")
    pairs = []
    for i, j in itertools.combinations(range(len(poses)), 2):
        d = float(
            np.min(np.hypot(poses[i][:, 0] - poses[j][:, 0], poses[i][:, 1] - poses[j][:, 1]))
        )
        pairs.append((i, j, d))
        if j >= 2 and d < 2 * cellmap.r_0:
            problems.append(f"robots {i} and {j}: separation {d:.4g} m < 2 r_0 (contact)")
    limits = []
    for i, cmd in enumerate(inputs[2:], start=2):
        u, w = float(np.abs(cmd[:, 0]).max()), float(np.abs(cmd[:, 1]).max())
        limits.append((u, w))
        u_FM, w_FM = cellmap.follower_limits(i)
        for name, value, limit in (("u_F", u, u_FM), ("w_F", w, w_FM)):
            if limit is not None and value > limit * (1 + LIMIT_RTOL):
                problems.append(f"follower {i}: |{name}| = {value:.4g} above the limit {limit:g}")
    return ConvoyReplay(
        t,
        tuple(poses),
        tuple(max_h),
        tuple(occluded),
        tuple(walls),
        tuple(pairs),
        tuple(limits),
        tuple(problems),
        note,
    )
