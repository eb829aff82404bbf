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
from viscert.invariance.options import MAX_GRID, MAX_MAX_BOXES
from viscert.models.parameters import FIELDS, SCENARIO_FIELDS

#: Long option names (with underscores) and the kind of value each takes: the scenario's from
#: the field table of viscert.models.parameters, then the method's.
FLOAT_KEYS = tuple(f.key for f in SCENARIO_FIELDS if f.kind is float)
BOOL_KEYS = tuple(f.key for f in SCENARIO_FIELDS if f.kind is bool)
INT_KEYS = ("grid", "max_boxes")
CHOICE_KEYS = {
    **{f.key: f.choices for f in SCENARIO_FIELDS if f.kind is str},
    "method": method_names(),
}
KEYS = (*FLOAT_KEYS, *BOOL_KEYS, *INT_KEYS, *CHOICE_KEYS)
#: A field of the model's ParameterError -> the option it came from.
FIELD_TO_KEY = {f.name: f.key for f in SCENARIO_FIELDS}
#: The allowed range of each integer key.
INT_RANGES = {"grid": (2, MAX_GRID), "max_boxes": (1, MAX_MAX_BOXES)}
#: Largest --config file [bytes].
MAX_CONFIG_BYTES = 100_000
_NAME_OF_KEY = {f.key: f.name for f in SCENARIO_FIELDS}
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
    add_scenario_options(p, footprint=True)
    p.add_argument(
        "--sos-file",
        metavar="FILE",
        help="with --method sos: write the certificate's multipliers to FILE "
        "(re-check it with `viscert check-sos FILE`)",
    )
    p.add_argument(
        "--max-sample-period",
        action="store_true",
        help="bisect the largest certified --sample-period (given --latency and the noise); "
        "JSON max_sample_period [s] with the certificate at that value",
    )
    p.add_argument(
        "--max-bearing-noise",
        action="store_true",
        help="bisect the largest certified --bearing-noise-deg at the given --sample-period; "
        "JSON max_bearing_noise_deg with the certificate at that value",
    )
    p.set_defaults(run=run)


def default_settings() -> dict[str, Any]:
    """The defaults of every key: the field table's, then the method's."""
    from viscert.invariance.certify import DEFAULT_GRID, DEFAULT_MAX_BOXES

    return {
        **{f.key: f.default for f in SCENARIO_FIELDS},
        "method": "auto",
        "grid": DEFAULT_GRID,
        "max_boxes": DEFAULT_MAX_BOXES,
    }


def checked(key: str, value: object) -> object:
    """``value`` for ``key`` if it has the right type and range, else ParameterError naming
    ``key``; the scenario keys are held to the field table (user units, e.g. degrees)."""
    from viscert.models.errors import ParameterError

    if key not in KEYS:
        raise ParameterError(key, value, "a known key (one of " + ", ".join(KEYS) + ")")
    if key in FLOAT_KEYS:
        return FIELDS[_NAME_OF_KEY[key]].check(value, user_unit=True, where=key)
    if key in BOOL_KEYS:
        if not isinstance(value, bool):
            raise ParameterError(key, value, "true or false")
        return value
    if key in INT_KEYS:
        low, high = INT_RANGES[key]
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise ParameterError(key, value, f"an integer in [{low}, {high}]")
        return value
    choices = CHOICE_KEYS[key]
    if value not in choices:
        raise ParameterError(key, value, "one of " + ", ".join(choices))
    return value


def read_config(path: str) -> dict[str, object]:
    """The checked keys of a TOML file; ParameterError for an unreadable or invalid one."""
    from viscert.models.map_format import read_toml

    table = read_toml(path, "config", MAX_CONFIG_BYTES)
    return {key: checked(key, value) for key, value in table.items()}


def given_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The keys given as flags on the command line, checked."""
    return {
        key: checked(key, getattr(args, key))
        for key in KEYS
        if getattr(args, key, None) is not None
    }


def settings(args: argparse.Namespace) -> dict[str, Any]:
    """Defaults, then the config file, then the flags given on the command line."""
    values = default_settings()
    if args.config is not None:
        values.update(read_config(args.config))
    values.update(given_flags(args))
    footprint = getattr(args, "footprint", None)
    if footprint is not None:
        values["footprint"] = read_footprint(footprint)
    return values


#: Largest --footprint file [bytes].
MAX_FOOTPRINT_BYTES = 100_000


def read_footprint(path: str) -> Any:
    """The validated footprint of a ``--footprint`` TOML file (ParameterError "footprint")."""
    from viscert.models.footprint import footprint_from_table
    from viscert.models.map_format import read_toml

    return footprint_from_table(read_toml(path, "footprint", MAX_FOOTPRINT_BYTES))


def build_scenario(values: dict[str, Any]) -> Any:
    """The validated Scenario; errors name the option (alpha_deg, rd, ...), not the field."""
    from viscert.models.errors import ParameterError
    from viscert.models.parameters import Scenario, model_value

    try:
        fields: dict[str, object] = {
            f.name: model_value(f.name, values[f.key]) for f in SCENARIO_FIELDS
        }
        if values.get("footprint") is not None:
            fields["footprint"] = values["footprint"].vertices
        return Scenario.from_dict(fields)
    except ParameterError as err:
        key = FIELD_TO_KEY.get(err.field, err.field)
        raise ParameterError(key, values.get(key, err.got), err.expected) from err


def continuous_only(scenario: Any, command: str) -> Any:
    """``scenario`` if its time model is all zero, else ParameterError naming the first field.

    Only ``certify`` proves sampled control, latency and noise (issue 11); a command that
    would silently prove the continuous-time loop instead must refuse them.
    """
    from viscert.models.errors import ParameterError
    from viscert.models.parameters import FIELDS, TIME_FIELDS, user_value

    for name in TIME_FIELDS:
        value = getattr(scenario.time, name)
        if value != 0.0:
            f = FIELDS[name]
            raise ParameterError(
                f.key,
                user_value(name, value),
                f"0 ({command} proves continuous-time control only; "
                "`viscert certify` proves the sampled loop)",
            )
    return scenario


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
        f"{'face':<22}{'h':<5}{'verdict':<11}{'margin':>13}{'boxes/points':>14}{'time [s]':>10}",
    ]
    if cert.scenario.footprint is not None:
        lines.insert(5, f"footprint:  {cert.scenario.footprint.to_json()} (F's camera frame, m)")
    for f in cert.faces:
        lines.append(
            f"{f.name:<22}{f.constraint:<5}{f.verdict.value:<11}{f.margin:>13.6g}"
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
        if cex.hdot_lower is not None:
            lines.append(f"  proved: hdot >= {cex.hdot_lower:.9g} > 0 ({cex.proof})")
        sim = cex.simulation
        if sim is not None:
            # how the replay ended: left K, or why not (cut short, below resolution)
            what = f"leaves K at t = {sim['t_exit']:.3g} s" if sim["leaves_K"] else sim["status"]
            lines.append(
                f"  simulation: {what}; max h = {sim['max_h']:.3g} over {sim['horizon']:g} s"
            )
    lines += ["", f"digest: {cert.digest()}"]
    return "\n".join(lines)


#: The budget flags each method ignores (given on the command line, they are an error).
UNUSED_BY_METHOD = {"sos": ("grid", "max_boxes"), "sampling": ("max_boxes",)}


def _check_method_options(args: argparse.Namespace, method: str) -> None:
    """A budget flag the chosen method does not use is an error, not a silent no-op.

    Only flags: a ``--config`` file may be shared by runs of several methods.
    """
    from viscert.models.errors import ParameterError

    for key in UNUSED_BY_METHOD.get(method, ()):
        if getattr(args, key, None) is not None:
            flag = "--" + key.replace("_", "-")
            raise ParameterError(flag, getattr(args, key), f"no {flag} with --method {method}")


def run(args: argparse.Namespace) -> int:
    """Validate everything, certify, then print (nothing is written before the result)."""
    values = settings(args)
    scenario = build_scenario(values)
    _check_method_options(args, values["method"])
    from viscert.cli.exit_codes import exit_code
    from viscert.invariance.certify import certify

    search = _search_field(args, values["method"])
    if search is not None:
        return _run_search(scenario, search, values["max_boxes"], args.json)
    sos_file = getattr(args, "sos_file", None)
    if sos_file is not None:
        from viscert.cli.output_paths import check_output_file

        check_output_file("sos_file", sos_file)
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
    strengthened = _strengthen(scenario, cert, progress is not None)
    sys.stdout.write(_output(cert, strengthened, args.json) + "\n")
    return exit_code(cert.verdict)


#: The search flags: field searched -> (flag, JSON key of the result, unit scale).
SEARCH_FLAGS = {
    "sample_period": ("--max-sample-period", "max_sample_period", 1.0),
    "bearing_noise": ("--max-bearing-noise", "max_bearing_noise_deg", math.pi / 180.0),
}


def _search_field(args: argparse.Namespace, method: str) -> str | None:
    """The field a search flag asks for (None: no search); bad combinations are errors."""
    from viscert.models.errors import ParameterError

    wanted = [
        f
        for f, (flag, _, _) in SEARCH_FLAGS.items()
        if getattr(args, flag[2:].replace("-", "_"), False)
    ]
    if not wanted:
        return None
    if len(wanted) > 1:
        raise ParameterError("--max-bearing-noise", True, "not with --max-sample-period")
    flag = SEARCH_FLAGS[wanted[0]][0]
    if method not in ("auto", "interval"):
        raise ParameterError("--method", method, f"auto or interval with {flag}")
    if getattr(args, "sos_file", None) is not None:
        raise ParameterError("--sos-file", args.sos_file, f"no --sos-file with {flag}")
    key = "sample_period" if wanted[0] == "sample_period" else "bearing_noise_deg"
    if getattr(args, key, None) is not None:
        raise ParameterError(
            f"--{key.replace('_', '-')}",
            getattr(args, key),
            f"not given with {flag} (it is searched)",
        )
    return wanted[0]


def _run_search(scenario: Any, field: str, max_boxes: int, as_json: bool) -> int:
    """The search of :mod:`viscert.invariance.sampled_search`; exit by the certificate found."""
    import dataclasses as dc

    from viscert.cli.exit_codes import exit_code
    from viscert.invariance.sampled_search import largest_certified

    _, key, scale = SEARCH_FLAGS[field]
    progress = None if as_json else StderrProgress(sys.stderr)
    try:
        result = largest_certified(scenario, field, max_boxes=max_boxes, progress=progress)
    finally:
        if progress is not None:
            progress.close()
    value = None if result.value is None else result.value / scale
    cert = dc.replace(
        result.certificate,
        extra={
            **result.certificate.extra,
            "requested_method": "interval",
            key: value,
            f"{key}_search": result.to_json(),
        },
    )
    if as_json:
        sys.stdout.write(cert.dumps() + "\n")
    else:
        found = "none (not certified even at 0)" if value is None else f"{value:.6g}"
        above = result.failed_above
        bound = "" if above is None else f" (not certified at {above / scale:.6g})"
        sys.stdout.write(f"{key}: {found}{bound}\ncertificate at that value:\n{report(cert)}\n")
    return exit_code(cert.verdict)


def _strengthen(scenario: Any, cert: Any, show: bool) -> dict[str, Any] | None:
    """Issue 12: an UNKNOWN certificate whose worst constant input only touches dK gets a
    replayed leader trajectory from the touch points (viscert.reachability.strengthen);
    evidence beside the verdict, never a change of it."""
    from viscert.invariance.certificate import Verdict

    if cert.verdict is not Verdict.UNKNOWN or not any(f.touch for f in cert.faces):
        return None
    if scenario.footprint is not None:  # the replay checks the triangle's h1-h3, not a footprint
        return None
    if show:
        sys.stderr.write("viscert: hdot = 0 at a touch point: searching a leader trajectory\n")
    from viscert.reachability.strengthen import trajectory_witness

    return trajectory_witness(scenario, cert)


def _output(cert: Any, strengthened: dict[str, Any] | None, as_json: bool) -> str:
    """The certificate (JSON or text) with ``trajectory_witness`` / ``trajectory_search``
    beside it: outside the digest, which covers the certificate alone."""
    if strengthened is None:
        return cert.dumps() if as_json else report(cert)
    if as_json:
        import json

        from viscert.invariance.certificate import finite_json

        out = cert.to_json()
        out["trajectory_witness"] = finite_json(strengthened["witness"])
        out["trajectory_search"] = finite_json(strengthened["searched"])
        return json.dumps(out, sort_keys=True, indent=2, allow_nan=False)
    witness = strengthened["witness"]
    if witness is None:
        tail = "no leader trajectory found that leaves K from the touch points"
    else:
        r = witness["replay"]
        tail = (
            f"leader trajectory from {witness['face']} ({witness['source']}) leaves K at t = "
            f"{r['t_exit']:.4g} s, max h = {r['max_h']:.3g}: {witness['proves']}"
        )
    return report(cert) + f"\ntrajectory witness: {tail}"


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
    text = cert.dumps() if as_json else report(cert)
    if run.certificates:
        from pathlib import Path

        from viscert.report.atomic_files import write_texts

        try:
            write_texts({Path(path): dumps(scenario, run.degree, run.certificates)})
        except OSError as err:
            raise ParameterError("sos_file", path, f"a writable path ({err.strerror})") from err
    sys.stdout.write(text + "\n")
    return exit_code(cert.verdict)
