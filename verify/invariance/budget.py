"""Work budgets of the numerical integrations, and how an integration ended.

Every replay, simulation and step-by-step enclosure in viscert takes one :class:`Budget`
(integrator steps and wall seconds) and reports an :class:`Outcome`. The budget is charged
inside the right-hand side, not only between steps, because one step of an adaptive
integrator can loop by itself: scipy's Runge-Kutta step retries with a smaller h until the
error estimate is < 1, and a NaN derivative makes h NaN, which is never below the minimum
step -- the hang of issue 16 (a counterexample at r = 0, where the law is undefined). A
non-finite derivative therefore stops the run as :attr:`Outcome.SINGULAR` at once.

The step budget is the deterministic limit (same input, same cut); the wall budget is the
backstop for slow machines and should be well above what the step budget takes.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from viscert.models.errors import ParameterError

#: Right-hand-side evaluations charged as one step: the 12 stages of DOP853 (scipy's
#: 8(5,3) pair); a rejected step costs as much as an accepted one and is charged alike.
EVALUATIONS_PER_STEP = 12


class Outcome(enum.Enum):
    """How an integration ended."""

    COMPLETED = "completed"  # reached the end of its horizon
    LEFT_K = "left K"  # the replayed state left the visibility set K
    EVENT = "event"  # a terminal event (e.g. the leader reached the goal)
    CUT_STEPS = "cut short: steps"
    CUT_WALL = "cut short: wall time"
    SINGULAR = "singular"  # non-finite rates or an unresolvable step (r -> 0, field centre)

    @property
    def cut_short(self) -> bool:
        """True when the run ended for lack of budget or at a singularity, not by itself."""
        return self in (Outcome.CUT_STEPS, Outcome.CUT_WALL, Outcome.SINGULAR)


@dataclass(frozen=True)
class Budget:
    """The most work one integration may do: ``max_steps`` steps and ``max_seconds`` [s]."""

    max_steps: int
    max_seconds: float

    def __post_init__(self) -> None:
        steps = self.max_steps
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise ParameterError("budget.max_steps", steps, "an integer >= 1")
        seconds = self.max_seconds
        if isinstance(seconds, bool) or not isinstance(seconds, int | float):
            raise ParameterError("budget.max_seconds", seconds, "a number > 0 [s]")
        if not (math.isfinite(seconds) and seconds > 0.0):
            raise ParameterError("budget.max_seconds", seconds, "a finite number > 0 [s]")

    def to_json(self) -> dict[str, float]:
        return {"max_steps": self.max_steps, "max_seconds": float(self.max_seconds)}


class IntegrationStopped(Exception):  # noqa: N818 (a stop, not an error of the caller)
    """Raised inside an integration (from its right-hand side) to end it; caught by the owner."""

    def __init__(self, outcome: Outcome, reason: str) -> None:
        super().__init__(f"{outcome.value}: {reason}")
        self.outcome = outcome
        self.reason = reason


class Meter:
    """Charges the work of ONE integration against a :class:`Budget` (mutable, private)."""

    def __init__(self, budget: Budget, clock: Callable[[], float] = time.monotonic) -> None:
        self.budget = budget
        self.clock = clock
        self.start = clock()
        self.evaluations = 0
        self.steps = 0

    @property
    def seconds(self) -> float:
        """Wall time since the meter was started [s]."""
        return self.clock() - self.start

    def step(self) -> None:
        """Charge one step (of a hand-written stepping loop); raise when over budget."""
        self.steps += 1
        self._check(self.steps)

    def evaluation(self, values: Sequence[float] = ()) -> None:
        """Charge one right-hand-side evaluation returning ``values`` (checked finite)."""
        self.evaluations += 1
        if not all(math.isfinite(v) for v in values):
            raise IntegrationStopped(
                Outcome.SINGULAR,
                "the closed-loop rates are not finite (the law is undefined there, or overflows)",
            )
        self._check(self.evaluations // EVALUATIONS_PER_STEP)

    def check(self) -> None:
        """Raise when the work so far (steps or evaluations) or the wall time is over budget."""
        self._check(max(self.steps, self.evaluations // EVALUATIONS_PER_STEP))

    def _check(self, steps: int) -> None:
        if steps > self.budget.max_steps:
            raise IntegrationStopped(
                Outcome.CUT_STEPS, f"step budget of {self.budget.max_steps} steps used up"
            )
        if self.seconds > self.budget.max_seconds:
            raise IntegrationStopped(
                Outcome.CUT_WALL, f"wall-time budget of {self.budget.max_seconds:g} s used up"
            )
