"""SOS certificate files: every multiplier as exact rationals (strings "p/q"), re-checkable.

:func:`verify_text` re-derives the polynomial set from the scenario stored in the file (the
same generation from :mod:`viscert.models.lie`, no solver), requires the file's conditions to match
it exactly, and runs the exact check of :mod:`viscert.invariance.sos.exact` on every condition. A
file
whose polynomials differ from the model's, or whose multipliers fail the identity or the
positive definiteness test, is rejected.
"""

from __future__ import annotations

import json
import re
from fractions import Fraction
from typing import Any

from viscert.invariance.certificate import scenario_json
from viscert.invariance.sos.exact import ExactCertificate, Matrix, check
from viscert.invariance.sos.polynomial import Monomial, Poly
from viscert.invariance.sos.putinar import Condition
from viscert.models.errors import ParameterError
from viscert.models.parameters import Scenario

FORMAT = "viscert-sos/1"
#: Reader limits: a file is untrusted input. The largest file [bytes] (a degree-4 file is
#: ~100 kB), the SOS degrees a file may claim (even, as sigma_0's; ``"degree": 1000`` hung the
#: re-derivation), the most digits of a numerator or denominator (Fraction("1e999999999")
#: would build a billion-digit integer), and the deepest JSON nesting (the format needs 6).
MAX_FILE_BYTES = 32_000_000
MIN_DEGREE, MAX_DEGREE = 4, 10
MAX_RATIONAL_DIGITS = 1000
MAX_NESTING = 16
_RATIONAL = re.compile(rf"-?[0-9]{{1,{MAX_RATIONAL_DIGITS}}}(/[0-9]{{1,{MAX_RATIONAL_DIGITS}}})?")
#: Layout version of the file (an int; bump when a key changes meaning). The reader accepts
#: this one, and its absence (files written before the key existed); any other value is
#: rejected naming ``schema_version``.
SCHEMA_VERSION = 1


def _q(x: Fraction) -> str:
    return f"{x.numerator}/{x.denominator}"


def _poly(p: Poly) -> list[list[Any]]:
    return [[list(m), _q(v)] for m, v in sorted(p.items())]


def _matrix(q: Matrix) -> list[list[str]]:
    return [[_q(v) for v in row] for row in q]


def to_json(scenario: Scenario, degree: int, certs: tuple[ExactCertificate, ...]) -> dict[str, Any]:
    """The file's content for the exactly checked (or to be checked) certificates ``certs``."""
    conditions = []
    for cert in certs:
        c = cert.condition
        conditions.append(
            {
                "face": c.face,
                "constraint": c.constraint,
                "vertex": [_q(v) for v in c.vertex],
                "variables": list(c.variables),
                "target": _poly(cert.target()),
                "delta": _q(cert.delta),
                "basis": [list(m) for m in c.basis],
                "gram": _matrix(cert.gram),
                "multipliers": [
                    {
                        "g": label,
                        "g_poly": _poly(g),
                        "basis": [list(m) for m in b],
                        "gram": _matrix(q),
                    }
                    for (label, g, b), q in zip(c.multipliers, cert.multiplier_grams, strict=True)
                ],
                "equalities": [
                    {
                        "e": label,
                        "e_poly": _poly(e),
                        "monomials": [list(m) for m in mons],
                        "lambda": [_q(v) for v in lam],
                    }
                    for (label, e, mons), lam in zip(c.equalities, cert.lambdas, strict=True)
                ],
            }
        )
    k1, k2 = certs[0].k1, certs[0].k2
    inputs = scenario_json(scenario)
    inputs["k1"], inputs["k2"] = float(k1), float(k2)  # the certified gains (exact floats)
    return {
        "format": FORMAT,
        "schema_version": SCHEMA_VERSION,
        # Slot 0 is rho / rho_max on the faces where rho varies (phi fixed): rho_max is L_s, or
        # a footprint bearing edge's far vertex range (polynomial.range_scale). On a footprint's
        # slanted or distance edge slots 0, 1 are cos, sin of phi - phi_r, the edge's frame
        # (edge_frame.py; re-derived from the footprint like everything else).
        "variables": [
            "cos(phi) or rho/rho_max (cos(phi - phi_r) on a slanted or distance edge)",
            "sin(phi) (sin(phi - phi_r) there)",
            "cos(theta)",
            "sin(theta)",
        ],
        "statement": "for each condition: -c^m t^n hdot_upper(vertex) - delta = sigma_0 + "
        "sum sigma_i g_i + sum lambda_j e_j, all Gram matrices positive definite",
        "scenario": inputs,
        "degree": degree,
        "k1": _q(k1),
        "k2": _q(k2),
        "conditions": conditions,
    }


def dumps(scenario: Scenario, degree: int, certs: tuple[ExactCertificate, ...]) -> str:
    return json.dumps(to_json(scenario, degree, certs), indent=1, sort_keys=True, allow_nan=False)


def scenario_from_json(data: dict[str, Any]) -> Scenario:
    """The scenario of a certificate's ``inputs``/``scenario`` block (validated)."""
    if not isinstance(data, dict):
        raise ParameterError("scenario", type(data).__name__, "an object of scenario fields")
    return Scenario.from_dict(data)


def _frac(text: str) -> Fraction:
    if not isinstance(text, str) or not _RATIONAL.fullmatch(text):
        shown = text if not isinstance(text, str) or len(text) <= 40 else text[:40] + "..."
        raise ParameterError(
            "rational", shown, f'a string "p/q" of at most {MAX_RATIONAL_DIGITS} digits each'
        )
    return Fraction(text)


def _nesting(text: str) -> int:
    """The deepest bracket nesting of a JSON text, outside strings (no recursion)."""
    depth = deepest = 0
    in_string = escaped = False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def _degree(value: object) -> int:
    ok = isinstance(value, int) and not isinstance(value, bool)
    if not (ok and MIN_DEGREE <= value <= MAX_DEGREE and value % 2 == 0):  # type: ignore[operator]
        raise ParameterError("degree", value, f"an even integer in [{MIN_DEGREE}, {MAX_DEGREE}]")
    return value  # type: ignore[return-value]


def _mono(m: list[int]) -> Monomial:
    if len(m) != 4 or not all(isinstance(e, int) and e >= 0 for e in m):
        raise ParameterError("monomial", m, "4 non-negative integer exponents")
    return (m[0], m[1], m[2], m[3])


def _rmatrix(rows: list[list[str]], n: int) -> Matrix:
    if len(rows) != n or any(len(r) != n for r in rows):
        raise ParameterError("gram", f"{len(rows)} rows", f"a {n} x {n} matrix")
    return tuple(tuple(_frac(v) for v in r) for r in rows)


def _certificate(
    entry: dict[str, Any], cond: Condition, k1: Fraction, k2: Fraction
) -> ExactCertificate:
    """The file's multipliers on the model's condition; structure must match exactly."""
    if [_mono(m) for m in entry["basis"]] != list(cond.basis):
        raise ParameterError("basis", cond.face, "the basis the model's degree gives")
    mults = entry["multipliers"]
    eqs = entry["equalities"]
    if len(mults) != len(cond.multipliers) or len(eqs) != len(cond.equalities):
        raise ParameterError("multipliers", cond.face, "one per constraint of the face")
    grams = []
    for m, (_, _, basis) in zip(mults, cond.multipliers, strict=True):
        if [_mono(x) for x in m["basis"]] != list(basis):
            raise ParameterError("multiplier basis", cond.face, "the model's")
        grams.append(_rmatrix(m["gram"], len(basis)))
    lambdas = []
    for e, (_, _, mons) in zip(eqs, cond.equalities, strict=True):
        if [_mono(x) for x in e["monomials"]] != list(mons) or len(e["lambda"]) != len(mons):
            raise ParameterError("lambda monomials", cond.face, "the model's")
        lambdas.append(tuple(_frac(v) for v in e["lambda"]))
    return ExactCertificate(
        condition=cond,
        k1=k1,
        k2=k2,
        delta=_frac(entry["delta"]),
        gram=_rmatrix(entry["gram"], len(cond.basis)),
        multiplier_grams=tuple(grams),
        lambdas=tuple(lambdas),
    )


def verify_text(text: str) -> tuple[bool, list[str]]:
    """(all conditions verified, messages). Raises ParameterError on a malformed file."""
    from viscert.invariance.sos import sos_conditions

    if len(text) > MAX_FILE_BYTES:
        raise ParameterError(
            "certificate file", f"{len(text)} characters", f"at most {MAX_FILE_BYTES}"
        )
    if _nesting(text) > MAX_NESTING:
        raise ParameterError("certificate file", "deeper nesting", f"at most {MAX_NESTING} levels")
    try:
        data = json.loads(text)
        if not isinstance(data, dict):
            raise ParameterError("certificate file", type(data).__name__, "a JSON object")
        if data.get("format") != FORMAT:
            raise ParameterError("format", data.get("format"), FORMAT)
        version = data.get("schema_version", SCHEMA_VERSION)
        if type(version) is not int or version != SCHEMA_VERSION:
            raise ParameterError("schema_version", version, f"{SCHEMA_VERSION} (an integer)")
        scenario = scenario_from_json(data["scenario"])
        degree = _degree(data["degree"])
        k1, k2 = _frac(data["k1"]), _frac(data["k2"])
        if (Fraction(scenario.gains.k1), Fraction(scenario.gains.k2)) != (k1, k2):
            raise ParameterError("k1, k2", (data["k1"], data["k2"]), "the scenario's gains")
        # keyed by any-length vertex: a stored vertex of the wrong length is simply foreign
        model: dict[tuple[str, tuple[Fraction, ...]], Condition] = {
            (c.face, c.vertex): c for c in sos_conditions(scenario, degree=degree)
        }
        entries, certs, foreign = [], [], []
        for entry in data["conditions"]:
            key = (entry["face"], tuple(_frac(v) for v in entry["vertex"]))
            if key not in model:  # well formed, but not a condition of the stored scenario
                foreign.append(key)
                continue
            entries.append(entry)
            certs.append(_certificate(entry, model[key], k1, k2))
    except (
        AttributeError,
        KeyError,
        TypeError,
        ValueError,
        ZeroDivisionError,
        RecursionError,
        OverflowError,
    ) as err:
        if isinstance(err, ParameterError):
            raise
        raise ParameterError("certificate file", repr(err), f"a {FORMAT} JSON file") from err
    messages = [
        f"{face} at vertex {v}: not a condition of the stored scenario" for face, v in foreign
    ]
    ok = not foreign
    covered = {(c.condition.face, c.condition.vertex) for c in certs}
    if covered != set(model):
        ok = False
        messages.append(f"{len(set(model) - covered)} model conditions have no certificate")
    for cert, entry in zip(certs, entries, strict=True):
        stored = {_mono(m): _frac(v) for m, v in entry["target"]}
        if stored != cert.target():
            ok = False
            messages.append(f"{cert.condition.face}: stored target differs from the model's")
            continue
        passed, msg = check(cert)
        ok &= passed
        if not passed:
            messages.append(msg)
    if ok:
        messages.append(f"{len(certs)} conditions verified exactly (k1 = {k1}, k2 = {k2})")
    return ok, messages
