"""The hj_reachability peer of ``viscert reach`` (issue 12), in its OWN environment.

hj_reachability (JAX) is not a dependency of viscert; install it apart, e.g.

    python3 -m venv /tmp/hj && /tmp/hj/bin/pip install hj-reachability
    /tmp/hj/bin/python tests/bench/bench_reach_hj.py

It solves the HJ variational inequality of the line-of-sight closed loop (7) + (12) with
the leader as the disturbance on a 51^3 grid of (x, y, beta) over a horizon of HORIZON
seconds and reports the "viable" fraction of K: grid states of K whose value stays >= 0.
A grid method, not a proof: the value is smeared over a few cells near dK (erosion), and a
violation thinner than one cell is invisible. The closed loop below is written out by hand
(no viscert import here); ``closed_loop`` takes the array module so that
``tests/test_reach_hj_dynamics.py`` checks it against viscert's generated form with numpy.
"""

from __future__ import annotations

import math
import time

GRID = 51
HORIZON = 5.0
FORMATION = {
    "alpha": math.radians(30.0),
    "L_s": 5.0,
    "r_0": 0.25,
    "r_d": 2.0,
    "u_LM": 1.0,
    "w_LM": 0.5,
    "k2": 2.0,
}


def closed_loop(xp, x, y, beta, u_L, w_L, *, k1, k2, r_d, u_LM):
    """(xdot, ydot, betadot) of the line-of-sight law (12) with feed-forward, module ``xp``."""
    rho2 = x * x + y * y
    rho = xp.sqrt(rho2)
    scale = 1.0 - r_d / rho  # r1 = r - r_d r / rho = scale * r
    r1x, r1y = scale * x, scale * y
    cb, sb = xp.cos(beta), xp.sin(beta)
    p_dot_r1 = -(x * r1x + y * r1y) / rho
    u_F = -k1 * xp.sign(r1x * cb + r1y * sb) * xp.sqrt(r1x**2 + r1y**2) - xp.sign(p_dot_r1) * u_LM
    xdot = u_F * cb - u_L + y * w_L
    ydot = u_F * sb - x * w_L
    psi = xp.arctan2(-y, -x)
    err = xp.mod(beta - psi + math.pi, 2 * math.pi) - math.pi
    varphi_dot = (x * ydot - y * xdot) / rho2
    return xdot, ydot, -k2 * err + varphi_dot - w_L


def constraints(xp, x, y, beta, *, alpha, L_s, r_0):
    """(h1, h2, h3) of K (8)-(9) and the collision face."""
    rho = xp.sqrt(x * x + y * y)
    phi = xp.mod(xp.arctan2(-y, -x) - beta + math.pi, 2 * math.pi) - math.pi
    return (xp.abs(phi) - alpha, rho - L_s * math.cos(alpha) / xp.cos(phi), 2 * r_0 - rho)


def run(k1: float, grid_size: int = GRID, horizon: float = HORIZON) -> dict[str, float]:
    # optional peers, installed apart (see the module docstring): absent from viscert's venv
    import hj_reachability as hj  # pyright: ignore[reportMissingImports]
    import jax.numpy as jnp  # pyright: ignore[reportMissingImports]

    f = FORMATION

    class Loop(hj.dynamics.ControlAndDisturbanceAffineDynamics):
        def __init__(self) -> None:
            super().__init__(
                "max",
                "min",
                hj.sets.Box(jnp.zeros(1), jnp.zeros(1)),
                hj.sets.Box(jnp.array([-f["u_LM"], -f["w_LM"]]), jnp.array([f["u_LM"], f["w_LM"]])),
            )

        def _rates(self, state, d):
            # Inside the collision disc (outside K) the law is singular at rho = 0, and a grid
            # node there would make the CFL step NaN: hold those nodes still.
            x, y = state[0], state[1]
            inside = x * x + y * y < f["r_0"] ** 2
            xs, ys = jnp.where(inside, f["r_0"], x), jnp.where(inside, 0.0, y)
            rates = jnp.stack(
                closed_loop(
                    jnp,
                    xs,
                    ys,
                    state[2],
                    d[0],
                    d[1],
                    k1=k1,
                    k2=f["k2"],
                    r_d=f["r_d"],
                    u_LM=f["u_LM"],
                )
            )
            return jnp.where(inside, 0.0, rates)

        def open_loop_dynamics(self, state, time):
            return self._rates(state, jnp.zeros(2))

        def control_jacobian(self, state, time):
            return jnp.zeros((3, 1))

        def disturbance_jacobian(self, state, time):
            zero = self._rates(state, jnp.zeros(2))
            return jnp.stack([self._rates(state, jnp.eye(2)[i]) - zero for i in range(2)], 1)

    L = f["L_s"] * 1.1
    grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(
        hj.sets.Box(jnp.array([-L, -L, -math.pi]), jnp.array([L, L, math.pi])),
        (grid_size,) * 3,
        periodic_dims=2,
    )
    X, Y, B = (grid.states[..., i] for i in range(3))
    h = jnp.max(
        jnp.stack(constraints(jnp, X, Y, B, alpha=f["alpha"], L_s=f["L_s"], r_0=f["r_0"])), axis=0
    )
    target = -h  # >= 0 exactly on K
    settings = hj.SolverSettings.with_accuracy(
        "very_high", hamiltonian_postprocessor=hj.solver.backwards_reachable_tube
    )
    start = time.perf_counter()
    values = hj.solve(
        settings, Loop(), grid, jnp.array([0.0, -horizon]), target, progress_bar=False
    )
    final = values[-1].block_until_ready()
    seconds = time.perf_counter() - start
    in_k = target >= 0
    viable = float(jnp.sum((final >= 0) & in_k) / jnp.sum(in_k))
    return {
        "k1": k1,
        "seconds": round(seconds, 1),
        "viable_fraction": round(viable, 4),
        "grid": grid_size,
        "horizon": horizon,
    }


if __name__ == "__main__":
    import sys

    # Optional: grid points per axis and horizon [s], e.g. ``31 2`` for a quick run.
    size = int(sys.argv[1]) if len(sys.argv) > 1 else GRID
    span = float(sys.argv[2]) if len(sys.argv) > 2 else HORIZON
    for gain in (1.5, 3.0):
        print(run(gain, size, span), flush=True)
