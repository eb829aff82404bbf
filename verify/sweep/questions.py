"""The questions a sweep asks at each point: ``certify``, ``region`` and ``envelope``.

Each question is a frozen value (it travels to the Dask workers by pickle) with the result
columns it fills, the scenario keys it chooses itself (``region`` the gains, ``envelope`` the
leader bounds it bisects) and :meth:`answer`, which runs the existing public functions
(:func:`viscert.invariance.certify.certify`, :func:`viscert.gains.region.gain_region`) and
returns the row's cells as text. Cells are deterministic: floats in ``repr`` (shortest
round-trip), no timings.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, Protocol

from viscert.models.errors import ParameterError
from viscert.models.parameters import FIELDS, Scenario

if TYPE_CHECKING:
    from viscert.invariance.certificate import Certificate

#: Most bisection steps of an envelope (each one a certificate per bisected bound).
MAX_STEPS = 40


def cell(value: object) -> str:
    """A table cell: '' for None, ``repr`` of a float (shortest round-trip), else str."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def digest_of(body: object) -> str:
    """sha256 of the canonical JSON of ``body`` (the form of a certificate's digest)."""
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


class Question(Protocol):
    """What a sweep computes at one point."""

    @property
    def name(self) -> str:
        """The SPEC's ``question``."""
        ...

    @property
    def columns(self) -> tuple[str, ...]:
        """The result columns this question fills, in order."""
        ...

    @property
    def chooses(self) -> tuple[str, ...]:
        """Config keys the question sets itself: neither an axis nor fixed."""
        ...

    def settings(self) -> dict[str, Any]:
        """The question and its options as JSON (what a row depends on beyond its point)."""
        ...

    def check(self, scenario: Scenario) -> None:
        """ParameterError when the question cannot be asked of ``scenario``."""
        ...

    def answer(self, scenario: Scenario) -> dict[str, str]:
        """The result cells at ``scenario``."""
        ...


def _certify(scenario: Scenario, method: str, grid: int, max_boxes: int) -> Certificate:
    from viscert.invariance.certify import certify

    return certify(scenario, method=method, grid=grid, max_boxes=max_boxes)


def _check_method(method: str, scenario: Scenario) -> None:
    from viscert.invariance.methods import method_named

    expected = method_named(method).applies_to(scenario)
    if expected is not None:
        raise ParameterError("law", scenario.law.kind.value, f"{expected} (method {method})")


@dataclass(frozen=True)
class CertifyQuestion:
    """Verdict, margin and digest of ``viscert certify`` with the same options."""

    method: str
    grid: int
    max_boxes: int
    name: str = "certify"

    columns = ("verdict", "margin", "method", "digest")
    chooses = ()

    def settings(self) -> dict[str, Any]:
        return asdict(self)

    def check(self, scenario: Scenario) -> None:
        _check_method(self.method, scenario)

    def answer(self, scenario: Scenario) -> dict[str, str]:
        cert = _certify(scenario, self.method, self.grid, self.max_boxes)
        return {
            "verdict": cert.verdict.value,
            "margin": cell(cert.margin),
            "method": cert.method,
            "digest": cert.digest(),
        }


@dataclass(frozen=True)
class RegionQuestion:
    """k2_min and, at ``k2``, the least k1 of the certified gain region (``viscert region``)."""

    k2: float | None
    k1_max: float
    k2_max: float
    name: str = "region"

    columns = ("verdict", "k2_min", "k2_min_lower", "k1_min", "k1_min_lower", "vertices", "digest")
    chooses = ("k1", "k2")

    def settings(self) -> dict[str, Any]:
        return asdict(self)

    def check(self, scenario: Scenario) -> None:
        return None

    def answer(self, scenario: Scenario) -> dict[str, str]:
        from viscert.gains.region import gain_region
        from viscert.invariance.certificate import finite_json

        region = gain_region(scenario, k1_max=self.k1_max, k2_max=self.k2_max, k2=self.k2)
        body = {
            "vertices": [list(v) for v in region.vertices],
            "halfplanes": [list(h) for h in region.halfplanes],
            "k2_min": region.k2_min,
            "k2_min_lower": region.k2_min_lower,
            "k1_min": region.k1_min,
            "k1_min_lower": region.k1_min_lower,
            "k2": region.k2_query,
            "box": list(region.box),
            "empty_reason": region.empty_reason,
            "inputs": {k: v for k, v in scenario.to_dict().items() if k not in ("k1", "k2")},
        }
        # certified: every vertex of the polygon has a certificate (unknown: no gains found)
        return {
            "verdict": "unknown" if region.empty else "certified",
            "k2_min": cell(region.k2_min),
            "k2_min_lower": cell(region.k2_min_lower),
            "k1_min": cell(region.k1_min),
            "k1_min_lower": cell(region.k1_min_lower),
            "vertices": cell(len(region.vertices)),
            "digest": digest_of(finite_json(body)),
        }


#: The bounds an envelope can bisect: config key -> the model field.
ENVELOPE_FIELDS = {"w_lm": "w_LM", "u_lm": "u_LM"}


@dataclass(frozen=True)
class EnvelopeQuestion:
    """The largest certified w_LM and u_LM at the point's gains, each by a bisection of proofs.

    Each bound is bisected on its own search interval, the other bound held at the point's
    value. ``<key>_max`` is a value with a certificate (empty: not even the low end is
    certified); ``<key>_bound`` the least value found without one (refuted or unknown;
    empty: the high end is certified). For w_LM the answer covers the whole of
    [0, w_lm_max]: the worst case a + |b_u| u_LM + |b_w| w_LM grows with w_LM at every point
    of dK and the law does not use w_LM. The law does use u_LM (the -sgn(p.r1) u_LM term of
    (12a)), so for u_LM only the reported value itself is proved.
    """

    of: tuple[str, ...]
    w_lm_range: tuple[float, float]
    u_lm_range: tuple[float, float]
    steps: int
    method: str
    grid: int
    max_boxes: int
    name: str = "envelope"

    @property
    def columns(self) -> tuple[str, ...]:
        bounds = tuple(c for key in self.of for c in (f"{key}_max", f"{key}_bound"))
        return ("verdict", *bounds, "digest")

    @property
    def chooses(self) -> tuple[str, ...]:
        return self.of

    def settings(self) -> dict[str, Any]:
        return asdict(self)

    def check(self, scenario: Scenario) -> None:
        _check_method(self.method, scenario)

    def answer(self, scenario: Scenario) -> dict[str, str]:
        cells: dict[str, str] = {}
        digests: list[str] = []
        verdict = "certified"
        for key in self.of:
            low, high = self.w_lm_range if key == "w_lm" else self.u_lm_range
            best, bound, cert = self._bisect(scenario, ENVELOPE_FIELDS[key], low, high)
            cells[f"{key}_max"] = cell(best)
            cells[f"{key}_bound"] = cell(bound)
            digests.append(cert.digest())
            if best is None and verdict == "certified":
                verdict = cert.verdict.value  # the low end's own verdict
        return {"verdict": verdict, **cells, "digest": digest_of(digests)}

    def _bisect(
        self, scenario: Scenario, name: str, low: float, high: float
    ) -> tuple[float | None, float | None, Certificate]:
        """(largest certified value, least value not certified, the certificate of the first)."""

        def at(value: float) -> Certificate:
            changed = Scenario.from_dict({**scenario.to_dict(), name: value})
            return _certify(changed, self.method, self.grid, self.max_boxes)

        from viscert.invariance.certificate import Verdict

        top = at(high)
        if top.verdict is Verdict.CERTIFIED:
            return high, None, top
        best = at(low)
        if best.verdict is not Verdict.CERTIFIED:
            return None, low, best
        for _ in range(self.steps):
            mid = 0.5 * (low + high)
            if not low < mid < high:  # the interval is one float wide
                break
            trial = at(mid)
            if trial.verdict is Verdict.CERTIFIED:
                low, best = mid, trial
            else:
                high = mid
        return low, high, best


#: The questions by name (the SPEC's ``question``).
QUESTIONS = ("certify", "region", "envelope")


def _options(where: str, table: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ParameterError(
            f"{where}.{unknown[0]}", table[unknown[0]], "one of " + ", ".join(allowed)
        )


def _int(where: str, value: object, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ParameterError(where, value, f"an integer in [{low}, {high}]")
    return value


def _method(where: str, value: object) -> str:
    from viscert.invariance.methods import method_names

    if value not in method_names():
        raise ParameterError(where, value, "one of " + ", ".join(method_names()))
    return str(value)


def _bound(where: str, key: str, value: object) -> float:
    """A number in the range of scenario field ``key`` (user unit)."""
    return float(FIELDS[key].check(value, user_unit=True, where=where))


def _budget(name: str, table: Mapping[str, Any]) -> tuple[str, int, int]:
    # the defaults and limits of `viscert certify --grid / --max-boxes`
    from viscert.invariance.certify import DEFAULT_GRID, DEFAULT_MAX_BOXES
    from viscert.invariance.options import MAX_GRID, MAX_MAX_BOXES

    method = _method(f"{name}.method", table.get("method", "auto"))
    grid = _int(f"{name}.grid", table.get("grid", DEFAULT_GRID), 2, MAX_GRID)
    boxes = _int(f"{name}.max_boxes", table.get("max_boxes", DEFAULT_MAX_BOXES), 1, MAX_MAX_BOXES)
    return method, grid, boxes


def question_from(name: str, table: Mapping[str, Any]) -> Question:
    """The question ``name`` with the options of its SPEC table ``[name]``, checked."""
    from viscert.gains.region import DEFAULT_K1_MAX, DEFAULT_K2_MAX

    if name == "certify":
        _options(name, table, ("method", "grid", "max_boxes"))
        return CertifyQuestion(*_budget(name, table))
    if name == "region":
        _options(name, table, ("k2", "k1_max", "k2_max"))
        k1_max = _bound("region.k1_max", "k1", table.get("k1_max", DEFAULT_K1_MAX))
        k2_max = _bound("region.k2_max", "k2", table.get("k2_max", DEFAULT_K2_MAX))
        k2 = table.get("k2")
        if k2 is not None:
            k2 = _bound("region.k2", "k2", k2)
            if not k2 <= k2_max:
                raise ParameterError("region.k2", k2, f"a number in (0, k2_max = {k2_max:g}]")
        return RegionQuestion(k2, k1_max, k2_max)
    if name == "envelope":
        return _envelope(table)
    raise ParameterError("question", name, "one of " + ", ".join(QUESTIONS))


#: Default search intervals of the envelope [rad/s], [m/s] and its bisection steps.
DEFAULT_W_LM_RANGE = (0.0, 2.0)
DEFAULT_U_LM_RANGE = (0.05, 5.0)
DEFAULT_STEPS = 10


def _envelope(table: Mapping[str, Any]) -> EnvelopeQuestion:
    keys = ("of", "w_lm_min", "w_lm_max", "u_lm_min", "u_lm_max", "steps", "method", "grid")
    _options("envelope", table, (*keys, "max_boxes"))
    of = table.get("of", list(ENVELOPE_FIELDS))
    if (
        not isinstance(of, list)
        or not of
        or any(k not in ENVELOPE_FIELDS for k in of)
        or len(set(of)) != len(of)
    ):
        raise ParameterError("envelope.of", of, "a list of distinct keys among w_lm, u_lm")
    ranges = {}
    for key, default in (("w_lm", DEFAULT_W_LM_RANGE), ("u_lm", DEFAULT_U_LM_RANGE)):
        field = ENVELOPE_FIELDS[key]
        low = _bound(f"envelope.{key}_min", field, table.get(f"{key}_min", default[0]))
        high = _bound(f"envelope.{key}_max", field, table.get(f"{key}_max", default[1]))
        if not low < high:
            raise ParameterError(f"envelope.{key}_max", high, f"a number > {key}_min = {low:g}")
        ranges[key] = (low, high)
    steps = _int("envelope.steps", table.get("steps", DEFAULT_STEPS), 0, MAX_STEPS)
    method, grid, boxes = _budget("envelope", table)
    return EnvelopeQuestion(tuple(of), ranges["w_lm"], ranges["u_lm"], steps, method, grid, boxes)
