"""The mission replay of a sampled follower: what the robot runs, not the idealisation.

With a non-zero time model (issue 11) the follower does not apply the law at its current
state. Every T_S seconds (samples at t_k = k T_S) it measures range and bearing of L with a
bounded error (rho_m = rho + e_rho, phi_m = phi + e_phi, |e_rho| <= E_R, |e_phi| <= E_PHI),
computes the law (12) at the measured state (:func:`viscert.models.sampled.measured_command`,
the same symbolic law as the certificate's) and applies that command from t_k + TAU, holding
it until the next command takes over. Before the first command arrives (t < TAU) it holds
the command of the measurement at t = 0 (the certificate's assumption: the loop starts with
a command computed from a measurement of a state of K).

The errors are drawn uniformly from the error box by ``numpy.random.default_rng(seed)``, one
pair per sample, so a replay is deterministic. Between two command changes both robots are
integrated by the mission simulation (:func:`viscert.mission.simulation.simulate_mission`),
with the leader's own events; the follower's command is constant there, so the sign()
switches of the law need no sliding modes (a held command does not chatter). T_S = 0 with a
latency or noise (a continuously measuring, delayed or noisy follower) is replayed with
samples every CONTINUOUS_PERIOD seconds, a stated stand-in.

The replay is a witness, never a proof: it is checked against the proved bounds (h_k <= 0,
the actuator limits, walls) by :func:`viscert.mission.tune.replay_problems`.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np
import sympy as sp
from viscert.mission.simulation import _MATH, _Mission, _Mode
from viscert.models import symbols as s
from viscert.models.cellmap import CellMap
from viscert.models.codegen import FloatArray
from viscert.models.leader_plan import LeaderPlan
from viscert.models.numeric import cartesian_to_polar
from viscert.models.parameters import LawKind, Scenario
from viscert.models.sampled import MEASURED, measured_command

#: Seed of the measurement errors of a replay.
NOISE_SEED = 0
#: Sample period [s] standing in for T_S = 0 with a latency or noise (module docstring).
CONTINUOUS_PERIOD = 0.01
#: Ticks closer than this [s] are one instant (t_k + TAU may meet a later t_k' up to rounding).
TICK_ATOL = 1e-12


def _sign(value: float) -> float:
    return float((value > 0.0) - (value < 0.0))


@cache
def measured_law(kind: LawKind) -> Callable[..., list[float]]:
    """(u_F, w_F) = f(rho_m, phi_m, theta_m, u_Lm, w_Lm, *scenario), from the symbolic law."""
    u_F, w_F = measured_command(kind)
    modules = [{"wrap": _MATH[0]["wrap"], "sign": _sign}, "math"]  # type: ignore[index]
    return sp.lambdify((*MEASURED, *s.SCENARIO), [u_F, w_F], modules=modules, cse=True)


class SampledMission(_Mission):
    """The mission with a held, delayed command from noisy samples (module docstring)."""

    def __init__(
        self,
        cellmap: CellMap,
        scenario: Scenario,
        plan: LeaderPlan,
        *,
        seed: int = NOISE_SEED,
        first_gap: float | None = None,
    ) -> None:
        super().__init__(cellmap, scenario, plan)
        t = scenario.time
        self.stand_in = t.sample_period == 0.0
        self.period = CONTINUOUS_PERIOD if self.stand_in else t.sample_period
        self.seed = seed
        #: Time from the sample at t = 0 to the next one (default T_S): the sampling's phase.
        self.first_gap = self.period if first_gap is None else first_gap
        if not 0.0 < self.first_gap <= self.period:
            raise ValueError(f"first_gap: got {first_gap}, expected in (0, {self.period}]")
        self.latency = t.latency
        self.noise = (t.range_noise, t.bearing_noise)
        self.command_law = measured_law(scenario.law.kind)
        self.rng = np.random.default_rng(seed)
        self.next_sample = 0  # index k of the next sample t_k = k T_S
        self.pending: list[tuple[float, tuple[float, float]]] = []
        #: (time from which, command): the held commands in order (for the recorded inputs).
        self.history: list[tuple[float, tuple[float, float]]] = []
        self.largest_error = (0.0, 0.0)

    def start(self, z: FloatArray, mode: _Mode) -> None:
        """The sample at t = 0; its command is also held before it arrives (t < TAU)."""
        command = self._measure(z, mode)
        self.history.append((0.0, command))
        self._queue(0.0, command)

    def _measure(self, z: FloatArray, mode: _Mode) -> tuple[float, float]:
        """The law at the measured state of the sample at ``z`` (errors drawn in their box)."""
        rho, theta, phi = (float(v) for v in cartesian_to_polar()(*self.relative(z)))
        e_r = float(self.rng.uniform(-self.noise[0], self.noise[0]))
        e_phi = float(self.rng.uniform(-self.noise[1], self.noise[1]))
        self.largest_error = (
            max(self.largest_error[0], abs(e_r)),
            max(self.largest_error[1], abs(e_phi)),
        )
        u_L, w_L = self.leader_input(z, mode)
        u_F, w_F = self.command_law(rho + e_r, phi + e_phi, theta, u_L, w_L, *self.params)
        self.next_sample += 1
        return float(u_F), float(w_F)

    def _queue(self, t: float, command: tuple[float, float]) -> None:
        if self.latency == 0.0:
            self.history.append((t, command))
        else:
            self.pending.append((t + self.latency, command))

    def sample_time(self, k: int) -> float:
        """t_k: 0, then first_gap + (k - 1) T_S (any phase of the sampling after t = 0)."""
        return 0.0 if k == 0 else self.first_gap + (k - 1) * self.period

    def next_tick(self, t: float) -> float:
        """The next instant after ``t`` at which a sample is taken or a command applied."""
        due = [self.sample_time(self.next_sample), *(at for at, _ in self.pending[:1])]
        return min(max(at, t + TICK_ATOL) for at in due)

    def tick(self, t: float, z: FloatArray, mode: _Mode) -> None:
        """Apply the commands due at ``t``, then take the sample due at ``t``."""
        while self.pending and self.pending[0][0] <= t + TICK_ATOL:
            self.history.append((t, self.pending.pop(0)[1]))
        if self.sample_time(self.next_sample) <= t + TICK_ATOL:
            self._queue(t, self._measure(z, mode))

    def held(self, t: float) -> tuple[float, float]:
        """The command in effect at ``t`` (right-continuous at a change)."""
        times = [at for at, _ in self.history]
        i = max(int(np.searchsorted(times, t + TICK_ATOL, side="right")) - 1, 0)
        return self.history[i][1]

    def inputs(self, z: FloatArray, mode: _Mode) -> tuple[tuple[float, float], list[float]]:
        return self.leader_input(z, mode), list(self.history[-1][1])

    def recorded_inputs(
        self, t: float, z: FloatArray, mode: _Mode
    ) -> tuple[tuple[float, float], list[float]]:
        return self.leader_input(z, mode), list(self.held(t))

    def event_functions(self, mode: _Mode) -> list[tuple[str, Callable[..., float], float]]:
        """The leader's events only: a held command has no switches."""
        events = super().event_functions(mode)
        return [e for e in events if not e[0].startswith(("switch", "leave"))]

    def replay_note(self) -> str:
        """How the follower ran, for the replay's events."""
        stand_in = " (stand-in for T_S = 0)" if self.stand_in else ""
        return (
            f"sampled follower: T_S = {self.period:g} s{stand_in}, TAU = {self.latency:g} s, "
            f"errors drawn in |e_rho| <= {self.noise[0]:g} m, |e_phi| <= {self.noise[1]:g} rad "
            f"(seed {self.seed}); {self.next_sample} samples"
        )
