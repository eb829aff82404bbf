"""``viscert certify``: certify, refute or leave undecided one parameter set.

Inputs come from the defaults (:func:`viscert.models.parameters.default_scenario`), then a TOML
file (``--config``, keys = the long option names with underscores), then the flags, each
overriding the one before. Exit 0 certified, 1 refuted, 3 unknown, 2 bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

from viscert.cli.scenario_options import add_scenario_options
from viscert.invariance.methods import method_names

#: Long option names (with underscores) and the kind of value each takes.
FLOAT_KEYS = ("alpha_deg", "range", "rd", "r0", "u_lm", "w_lm", "k1", "k2", "gamma_deg")
BOOL_KEYS = ("forward_only", "no_collision")
INT_KEYS = ("grid", "max_boxes")
CHOICE_KEYS = {
    "law": ("los", "fixed", "los-measured"),
    "method": method_names(),
}
KEYS = (*FLOAT_KEYS, *BOOL_KEYS, *INT_KEYS, *CHOICE_KEYS)
#: A field of the model's ParameterError -> the option it came from.
FIELD_TO_KEY = {
    "alpha": "alpha_deg",
    "L_s": "range",
    "r_d": "rd",
    "r_0": "r0",
    "u_LM": "u_lm",
    "w_LM": "w_lm",
    "gamma": "gamma_deg",
}
#: Progress on stderr: shown on a TTY, or once a run has taken this long [s].
PROGRESS_AFTER = 2.0
#: Least time between two progress lines [s].
PROGRESS_EVERY = 0.25


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``certify`` with its options (all default to None: see :func:`settings`)."""
    p = subparsers.add_parser(
        "certify",
        help="certify that F keeps L in view on all of dK (or refute it)",
        description="Certify, refute or leave undecided visibility maintenance for one "
        "parameter set. Unset options take the values of "
        "viscert.models.parameters.default_scenario(), then of --config, then of the flags. "
        "Exit 0 certified, 1 refuted, 3 unknown, 2 bad input.",
    )
    add_scenario_options(p)
    p.add_argument(
        "--sos-file",
        metavar="FILE",
        help="with --method sos: write the certificate's multipliers to FILE "
        "(re-check it with `viscert check-sos FILE`)",
    )
    p.set_defaults(run=run)


def default_settings() -> dict[str, Any]:
    """The defaults of every key, from :func:`viscert.models.parameters.default_scenario`."""
    from viscert.invariance.certify import DEFAULT_GRID, DEFAULT_MAX_BOXES
    from viscert.models.parameters import default_scenario

    sc = default_scenario()
    return {
        "alpha_deg": math.degrees(sc.sensor.alpha),
        "range": sc.sensor.L_s,
        "rd": sc.formation.r_d,
        "r0": sc.formation.r_0,
        "u_lm": sc.leader.u_LM,
        "w_lm": sc.leader.w_LM,
        "forward_only": sc.leader.forward_only,
        "k1": sc.gains.k1,
        "k2": sc.gains.k2,
        "law": sc.law.kind.value,
        "gamma_deg": math.degrees(sc.law.gamma),
        "no_collision": not sc.include_collision,
        "method": "auto",
        "grid": DEFAULT_GRID,
        "max_boxes": DEFAULT_MAX_BOXES,
    }


def checked(key: str, value: object) -> object:
    """``value`` for ``key`` if it has the right type, else ParameterError naming ``key``."""
    from viscert.models.errors import ParameterError

    if key not in KEYS:
        raise ParameterError(key, value, "a known key (one of " + ", ".join(KEYS) + ")")
    if key in FLOAT_KEYS:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(key, value, "a number")
        if not math.isfinite(value):
            raise ParameterError(key, value, "a finite number")
        return float(value)
    if key in BOOL_KEYS:
        if not isinstance(value, bool):
            raise ParameterError(key, value, "true or false")
        return value
    if key in INT_KEYS:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(key, value, "an integer")
        return value
    choices = CHOICE_KEYS[key]
    if value not in choices:
        raise ParameterError(key, value, "one of " + ", ".join(choices))
    return value


def read_config(path: str) -> dict[str, object]:
    """The checked keys of a TOML file; ParameterError for an unreadable or invalid one."""
    import tomllib

    from viscert.models.errors import ParameterError

    try:
        with open(path, "rb") as handle:
            table = tomllib.load(handle)
    except OSError as err:
        raise ParameterError("config", path, f"a readable file ({err.strerror})") from err
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ParameterError("config", path, f"valid TOML ({err})") from err
    return {key: checked(key, value) for key, value in table.items()}


def settings(args: argparse.Namespace) -> dict[str, Any]:
    """Defaults, then the config file, then the flags given on the command line."""
    values = default_settings()
    if args.config is not None:
        values.update(read_config(args.config))
    for key in KEYS:
        flag = getattr(args, key, None)
        if flag is not None:
            values[key] = checked(key, flag)
    return values


def build_scenario(values: dict[str, Any]) -> Any:
    """The validated Scenario; errors name the option (alpha_deg, rd, ...), not the field."""
    from viscert.models.errors import ParameterError
    from viscert.models.parameters import (
        FollowerLaw,
        Formation,
        Gains,
        LawKind,
        LeaderBounds,
        Scenario,
        Sensor,
    )

    if not 0.0 < values["alpha_deg"] < 90.0:
        raise ParameterError("alpha_deg", values["alpha_deg"], "a half angle in (0, 90) deg")
    if not -180.0 < values["gamma_deg"] <= 180.0:
        raise ParameterError("gamma_deg", values["gamma_deg"], "an angle in (-180, 180] deg")
    try:
        sensor = Sensor(alpha=math.radians(values["alpha_deg"]), L_s=values["range"])
        return Scenario(
            formation=Formation(r_0=values["r0"], r_d=values["rd"], sensor=sensor),
            leader=LeaderBounds(values["u_lm"], values["w_lm"], values["forward_only"]),
            gains=Gains(values["k1"], values["k2"]),
            law=FollowerLaw(LawKind(values["law"]), math.radians(values["gamma_deg"])),
            include_collision=not values["no_collision"],
        )
    except ParameterError as err:
        key = FIELD_TO_KEY.get(err.field, err.field)
        raise ParameterError(key, values.get(key, err.got), err.expected) from err


class StderrProgress:
    """Progress lines on ``stream``: at once on a TTY, else only after PROGRESS_AFTER s."""

    def __init__(self, stream: TextIO, clock: Callable[[], float] = time.monotonic) -> None:
        self.stream = stream
        self.clock = clock
        self.start = clock()
        self.last = -math.inf
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.shown = False

    def __call__(self, stage: str, count: int | None = None) -> None:
        now = self.clock()
        if not (self.tty or now - self.start >= PROGRESS_AFTER) or now - self.last < PROGRESS_EVERY:
            return
        self.last = now
        done = "" if count is None else f": {count}"
        line = f"viscert: {now - self.start:6.1f} s  {stage}{done}"
        self.stream.write(f"\r{line:<72}" if self.tty else line + "\n")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\r" + " " * 72 + "\r")
            self.stream.flush()


def report(cert: Any) -> str:
    """The readable report: verdict, margin, method, arithmetic, faces, counterexample."""
    lines = [
        f"verdict:    {cert.verdict.value}",
        f"margin:     {cert.margin:.6g}  (max hdot over dK: "
        + ("proved upper bound)" if cert.method in ("interval", "sos") else "largest sample)"),
        f"method:     {cert.method} (requested {cert.extra.get('requested_method', '?')})",
        f"arithmetic: {cert.arithmetic}",
        f"reason:     {cert.reason}",
        "",
        f"{'face':<22}{'h':<4}{'verdict':<11}{'margin':>13}{'boxes/points':>14}{'time [s]':>10}",
    ]
    for f in cert.faces:
        lines.append(
            f"{f.name:<22}{f.constraint:<4}{f.verdict.value:<11}{f.margin:>13.6g}"
            f"{f.boxes:>14}{f.seconds:>10.3f}"
        )
    if cert.method == "interval":
        lines += [f"  {f.name}: {f.note}" for f in cert.faces if f.verdict.value == "unknown"]
    for f in cert.faces:
        if f.verdict.value == "unknown" and f.unresolved:
            lines += ["", f"undecided on {f.name}: {f.note}"]
    cex = cert.counterexample
    if cex is not None:
        lines += [
            "",
            f"counterexample on {cex.face} ({cex.constraint}):",
            "  q = [x, y, beta] = [" + ", ".join(f"{v:.9g}" for v in cex.q) + "]",
            "  v_L = [u_L, w_L] = [" + ", ".join(f"{v:.9g}" for v in cex.v_L) + "]",
            f"  hdot = {cex.hdot:.9g}",
        ]
        sim = cex.simulation
        if sim is not None:
            if sim["leaves_K"]:
                what = f"leaves K at t = {sim['t_exit']:.3g} s"
            else:
                what = f"does not leave K ({sim['status']})"
            lines.append(
                f"  simulation: {what}; max h = {sim['max_h']:.3g} over {sim['horizon']:g} s"
            )
    lines += ["", f"digest: {cert.digest()}"]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Validate everything, certify, then print (nothing is written before the result)."""
    values = settings(args)
    scenario = build_scenario(values)
    from viscert.cli.exit_codes import exit_code
    from viscert.invariance.certify import certify

    sos_file = getattr(args, "sos_file", None)
    if sos_file is not None:
        return _certify_sos_to_file(scenario, sos_file, args.json, values["method"])
    progress = None if args.json else StderrProgress(sys.stderr)
    try:
        cert = certify(
            scenario,
            method=values["method"],
            grid=values["grid"],
            max_boxes=values["max_boxes"],
            progress=progress,
        )
    finally:
        if progress is not None:
            progress.close()
    sys.stdout.write((cert.dumps() if args.json else report(cert)) + "\n")
    return exit_code(cert.verdict)


def _certify_sos_to_file(scenario: Any, path: str, as_json: bool, method: str) -> int:
    """SOS certificate plus its multipliers file (written only once the result is known)."""
    from viscert.cli.exit_codes import exit_code
    from viscert.invariance.sos import certificate_of_run, sos_search
    from viscert.invariance.sos.certificate_file import dumps
    from viscert.models.errors import ParameterError

    if method != "sos":
        raise ParameterError("sos_file", path, "to be used with --method sos")
    run = sos_search(scenario, mode="margin")
    base = certificate_of_run(scenario, run)
    # The same certificate as `certify --method sos` gives (viscert.invariance.certify adds this
    # too).
    cert = dataclasses.replace(base, extra={**base.extra, "requested_method": method})
    if run.certificates:
        try:
            with open(path, "w", encoding="utf-8") as handle:
                handle.write(dumps(scenario, run.degree, run.certificates))
        except OSError as err:
            raise ParameterError("sos_file", path, f"a writable path ({err.strerror})") from err
    sys.stdout.write((cert.dumps() if as_json else report(cert)) + "\n")
    return exit_code(cert.verdict)
