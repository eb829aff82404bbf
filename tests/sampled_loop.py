"""An independent simulation of the sampled follower loop (the oracle of the sampled tests).

Nothing here comes from viscert's model or certifier: the kinematics (7), the constraints
(8)-(9) and h3, and the line-of-sight law without feed-forward (12) are typed in from the
paper, in Cartesian leader-frame coordinates (x, y, beta), and integrated with a fixed-step
RK4 of our own. The follower samples its range and bearing every T_S, adds a measurement
error of worst sign (the vertex of the error box that makes the nearest constraint grow
fastest at the sample), computes the law and applies it TAU later, holding it until the
next command. The leader chooses, at every integration step, the vertex of its input box
that makes the nearest constraint grow fastest (a greedy adversary, re-chosen each step).
Vectorised over many starts at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
#: Finite-difference step of the adversary's hdot estimate (h is smooth near K).
FD_STEP = 1e-7


@dataclass(frozen=True)
class Loop:
    """The formation, gains and time model (SI units, angles in rad)."""

    alpha: float
    L_s: float
    r_0: float
    r_d: float
    u_LM: float
    w_LM: float
    k1: float
    k2: float
    T_S: float
    tau: float = 0.0
    e_r: float = 0.0
    e_phi: float = 0.0


def polar(x: Array, y: Array, beta: Array) -> tuple[Array, Array]:
    """Range and bearing of L seen from F: rho = |r|, phi = wrap(atan2(-y, -x) - beta)."""
    rho = np.hypot(x, y)
    phi = np.angle(np.exp(1j * (np.arctan2(-y, -x) - beta)))
    return rho, phi


def constraints(loop: Loop, x: Array, y: Array, beta: Array) -> Array:
    """(h1, h2, h3) stacked, shape (3, n): |phi| - alpha, rho - L_s cos a / cos phi, 2 r0 - rho."""
    rho, phi = polar(x, y, beta)
    cos_phi = np.maximum(np.cos(phi), 1e-12)
    return np.stack(
        [
            np.abs(phi) - loop.alpha,
            rho - loop.L_s * np.cos(loop.alpha) / cos_phi,
            2.0 * loop.r_0 - rho,
        ]
    )


def law(loop: Loop, rho_m: Array, phi_m: Array) -> tuple[Array, Array]:
    """(12) for the line of sight without feed-forward, at the *measured* range and bearing."""
    u_F = -loop.k1 * (loop.r_d - rho_m) - loop.u_LM * np.sign(loop.r_d - rho_m)
    return u_F, loop.k2 * phi_m


def rates(q: Array, u_F: Array, w_F: Array, u_L: Array, w_L: Array) -> Array:
    """(7): xdot = u_F cos b - u_L + y w_L, ydot = u_F sin b - x w_L, betadot = w_F - w_L."""
    x, y, beta = q
    return np.stack([u_F * np.cos(beta) - u_L + y * w_L, u_F * np.sin(beta) - x * w_L, w_F - w_L])


def _nearest_rate(loop: Loop, q: Array, qdot: Array) -> Array:
    """d/dt of the largest constraint (the nearest to being violated), by central difference."""
    h = constraints(loop, *q)
    k = np.argmax(h, axis=0)
    ahead = constraints(loop, *(q + FD_STEP * qdot))
    behind = constraints(loop, *(q - FD_STEP * qdot))
    pick = np.arange(q.shape[1])
    return (ahead[k, pick] - behind[k, pick]) / (2.0 * FD_STEP)


def _worst(loop: Loop, q: Array, options: list[tuple[Array, ...]]) -> NDArray[np.intp]:
    """Index (per start) of the option (u_F, w_F, u_L, w_L) with the largest nearest rate."""
    scores = np.stack([_nearest_rate(loop, q, rates(q, *o)) for o in options])
    return np.argmax(scores, axis=0)


def _leader_vertices(loop: Loop, n: int) -> list[tuple[Array, Array]]:
    return [
        (np.full(n, su * loop.u_LM), np.full(n, sw * loop.w_LM))
        for su in (-1.0, 1.0)
        for sw in (-1.0, 1.0)
    ]


def _sample(loop: Loop, q: Array) -> tuple[Array, Array]:
    """The command from a measurement of q with the error vertex of worst sign."""
    n = q.shape[1]
    rho, phi = polar(*q)
    commands = []
    for er in (-loop.e_r, loop.e_r):
        for ep in (-loop.e_phi, loop.e_phi):
            commands.append(law(loop, rho + er, phi + ep))
    # Worst sign: the error vertex whose command, under the worst leader, pushes out fastest.
    best = np.full(n, -np.inf)
    chosen_u, chosen_w = commands[0]
    for u_F, w_F in commands:
        score = np.max(
            np.stack(
                [_nearest_rate(loop, q, rates(q, u_F, w_F, *v)) for v in _leader_vertices(loop, n)]
            ),
            axis=0,
        )
        better = score > best
        best = np.where(better, score, best)
        chosen_u = np.where(better, u_F, chosen_u)
        chosen_w = np.where(better, w_F, chosen_w)
    return chosen_u, chosen_w


def simulate(loop: Loop, q0: Array, horizon: float, substeps: int = 10) -> Array:
    """max over time of max(h1, h2, h3) for each start (columns of q0, shape (3, n)).

    The held command switches every T_S (commands wait TAU in a queue); the leader is
    re-chosen each of the ``substeps`` RK4 steps per period.
    """
    q = np.array(q0, dtype=np.float64)
    n = q.shape[1]
    dt = loop.T_S / substeps
    delay = round(loop.tau / dt)
    # Commands in flight: the command applied at step i was sampled at step i - delay.
    held_u, held_w = _sample(loop, q)
    queue: list[tuple[int, Array, Array]] = []
    worst = np.max(constraints(loop, *q), axis=0)
    steps = int(np.ceil(horizon / dt))
    vertices = _leader_vertices(loop, n)
    for i in range(steps):
        if i % substeps == 0 and i > 0:
            queue.append((i + delay, *_sample(loop, q)))
        while queue and queue[0][0] <= i:
            _, held_u, held_w = queue.pop(0)
        pick = _worst(loop, q, [(held_u, held_w, *v) for v in vertices])
        u_L = np.choose(pick, [v[0] for v in vertices])
        w_L = np.choose(pick, [v[1] for v in vertices])
        k1 = rates(q, held_u, held_w, u_L, w_L)
        k2 = rates(q + 0.5 * dt * k1, held_u, held_w, u_L, w_L)
        k3 = rates(q + 0.5 * dt * k2, held_u, held_w, u_L, w_L)
        k4 = rates(q + dt * k3, held_u, held_w, u_L, w_L)
        q = q + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        worst = np.maximum(worst, np.max(constraints(loop, *q), axis=0))
    return worst


def boundary_starts(loop: Loop, n: int, inset: float, seed: int) -> Array:
    """``n`` random states ``inset`` inside each kind of face of dK (side, front, collision)."""
    rng = np.random.default_rng(seed)
    kind = rng.integers(0, 3, n)
    theta = rng.uniform(-np.pi, np.pi, n)
    side = rng.choice([-1.0, 1.0], n)
    free_phi = rng.uniform(-1.0, 1.0, n) * (loop.alpha - inset)
    phi = np.where(kind == 0, side * (loop.alpha - inset), free_phi)
    front = loop.L_s * np.cos(loop.alpha) / np.cos(phi)
    inner = rng.uniform(2 * loop.r_0 + inset, front - inset)
    rho = np.where(kind == 0, inner, np.where(kind == 1, front - inset, 2 * loop.r_0 + inset))
    beta = theta + np.pi - phi
    return np.stack([rho * np.cos(theta), rho * np.sin(theta), beta])
