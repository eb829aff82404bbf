"""Proved bounds of the follower's inputs over its certified set K: what a link hands down.

A certified link keeps its state in K for every admissible leader input, so the follower's
commands stay within max over K x leader box of u_F and w_F (12). Those maxima are what the
next link of a convoy may assume of its leader. They are proved with the actuator-limit
machinery (:mod:`viscert.models.actuation`): sign * input - L < 0 on K is certified by the
interval branch and bound (arb), whose margin is the largest box upper bound, so
max(sign * input) <= L + margin. L starts at a sampled maximum (a guess, not a proof) plus a
little, and rises past any counterexample the proof finds.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from viscert.invariance.certificate import FaceResult, Verdict
from viscert.models.actuation import k_region, limit_split
from viscert.models.errors import ParameterError
from viscert.models.numeric import split_model
from viscert.models.parameters import LeaderBounds, Scenario

#: Points per coordinate of K (frac, theta, phi) of the sampled guess of each maximum.
GUESS_GRID = 40
#: The first trial limit is the sampled maximum plus this share of it (and GUESS_PAD_ABS).
GUESS_PAD_REL = 1e-3
GUESS_PAD_ABS = 1e-6
#: Trials of the limit (each after a counterexample above the last one).
MAX_TRIALS = 4
#: ULPs added to L + margin: the float sum is rounded once, the bound must stay above it.
ROUND_UP_ULPS = 2


@dataclass(frozen=True)
class InputBound:
    """max over K and the leader box of ``sign * input`` <= ``value`` (None: not proved)."""

    input: str  # "u_F" or "w_F"
    sign: int
    value: float | None
    proof: FaceResult | None
    reason: str

    def to_json(self) -> dict[str, object]:
        return {
            "input": self.input,
            "sign": self.sign,
            "bound": self.value,
            "verdict": None if self.proof is None else self.proof.verdict.value,
            "boxes": None if self.proof is None else self.proof.boxes,
            "reason": self.reason,
        }


@dataclass(frozen=True)
class HandedDown:
    """The follower's proved input bounds: u_F in [u_min, u_max], |w_F| <= w_max."""

    bounds: tuple[InputBound, ...]

    def _value(self, which: str, sign: int) -> float | None:
        for b in self.bounds:
            if b.input == which and b.sign == sign:
                return b.value
        raise KeyError((which, sign))

    @property
    def proved(self) -> bool:
        return all(b.value is not None for b in self.bounds)

    @property
    def u_max(self) -> float | None:
        return self._value("u_F", 1)

    @property
    def u_min(self) -> float | None:
        low = self._value("u_F", -1)
        return None if low is None else -low

    @property
    def w_max(self) -> float | None:
        up, low = self._value("w_F", 1), self._value("w_F", -1)
        return None if up is None or low is None else max(up, low)

    def leader_bounds(self) -> LeaderBounds:
        """The leader box of the next link: forward-only when u_F >= 0 is proved.

        ParameterError when a bound is missing or not a valid leader bound (> 0).
        """
        u_max, u_min, w_max = self.u_max, self.u_min, self.w_max
        if u_max is None or u_min is None or w_max is None:
            missing = next(b for b in self.bounds if b.value is None)
            raise ParameterError(f"{missing.input} bound", None, "a proved bound")
        forward = u_min >= 0.0
        u_LM = u_max if forward else max(u_max, -u_min)
        return LeaderBounds(u_LM, max(w_max, 0.0), forward_only=forward)

    def to_json(self) -> dict[str, object]:
        return {
            "u_F_max": self.u_max,
            "u_F_min": self.u_min,
            "w_F_abs_max": self.w_max,
            "forward_only": None if self.u_min is None else self.u_min >= 0.0,
            "proofs": [b.to_json() for b in self.bounds],
        }


def sampled_maximum(scenario: Scenario, which: str, sign: int) -> float:
    """The largest sampled sign * input over a grid of K (worst leader vertex); a guess."""
    from viscert.invariance.sampling import margin_at

    collision = scenario.include_collision
    model = split_model(
        k_region(collision), limit_split(scenario.law.kind, which, sign, 0.0, collision)
    )
    axes = [np.linspace(lo, hi, GUESS_GRID) for lo, hi in model.bounds(scenario)]
    grid = np.meshgrid(*axes, indexing="ij", sparse=True)
    value = float(np.max(margin_at(model, scenario, *grid)))
    return value if math.isfinite(value) else 0.0


def prove_bound(scenario: Scenario, which: str, sign: int, *, max_boxes: int) -> InputBound:
    """A proved upper bound of max over K of sign * input (module docstring)."""
    from viscert.invariance.branch_and_bound import bound_face

    guess = sampled_maximum(scenario, which, sign)
    limit = guess + max(GUESS_PAD_REL * abs(guess), GUESS_PAD_ABS)
    result: FaceResult | None = None
    for _ in range(MAX_TRIALS):
        region = dataclasses.replace(
            k_region(scenario.include_collision),
            name=f"{'+' if sign > 0 else '-'}{which} bound",
        )
        split = limit_split(scenario.law.kind, which, sign, limit, scenario.include_collision)
        model = split_model(region, split)
        quantity = f"{'+' if sign > 0 else '-'}{which} - {limit:.17g}"
        result = bound_face(
            model, scenario, max_boxes=max_boxes, quantity=quantity, why="the trial limit"
        )
        if result.verdict is Verdict.CERTIFIED:
            value = limit + result.margin
            for _ in range(ROUND_UP_ULPS):
                value = math.nextafter(value, math.inf)
            return InputBound(which, sign, value, result, "interval branch and bound (arb)")
        if result.verdict is not Verdict.REFUTED or not math.isfinite(result.margin):
            return InputBound(which, sign, None, result, f"not proved: {result.note}")
        # a point above the trial limit: raise the limit past it
        limit = max(limit, limit + result.margin) * (1.0 + 10 * GUESS_PAD_REL) + GUESS_PAD_ABS
    return InputBound(which, sign, None, result, f"not proved within {MAX_TRIALS} trial limits")


def hand_down(scenario: Scenario, *, max_boxes: int) -> HandedDown:
    """The four proved bounds +-u_F, +-w_F over K for ``scenario`` (its gains and leader)."""
    return HandedDown(
        tuple(
            prove_bound(scenario, which, sign, max_boxes=max_boxes)
            for which in ("u_F", "w_F")
            for sign in (1, -1)
        )
    )
