"""The result table of a sweep: one CSV row per point, in the order of the points.

Columns: every scenario field (its ``--config`` key, the user's unit), then the question's
result columns, then ``spec_digest`` (the question and its options) and ``error`` (empty unless
the point could not be computed; its verdict is then ``unknown``). No timings: the same SPEC
gives the same bytes whatever the number or kind of workers. :func:`read_rows` reads a table
back for a resumed run and refuses one written for another SPEC.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Mapping
from pathlib import Path

from viscert.models.errors import ParameterError
from viscert.models.parameters import SCENARIO_FIELDS
from viscert.sweep.questions import cell
from viscert.sweep.spec import Point, SweepSpec

#: Largest table read back for a resumed run [bytes].
MAX_TABLE_BYTES = 200_000_000
#: The columns after the question's.
TAIL_COLUMNS = ("spec_digest", "error")
PARAM_COLUMNS = tuple(f.key for f in SCENARIO_FIELDS)

Row = dict[str, str]
#: A point's identity in a table: its parameter cells.
PointKey = tuple[str, ...]


def columns(spec: SweepSpec) -> tuple[str, ...]:
    return (*PARAM_COLUMNS, *spec.question.columns, *TAIL_COLUMNS)


def point_key(point: Point) -> PointKey:
    return tuple(cell(value) for _, value in point.values)


def row_key(row: Mapping[str, str]) -> PointKey:
    return tuple(row[c] for c in PARAM_COLUMNS)


def make_row(spec: SweepSpec, point: Point, cells: Mapping[str, str], error: str = "") -> Row:
    """The full row of ``point``: parameters, the question's cells, the SPEC digest, error."""
    params = dict(zip(PARAM_COLUMNS, point_key(point), strict=True))
    answer = {c: cells.get(c, "") for c in spec.question.columns}
    return {**params, **answer, "spec_digest": spec.digest(), "error": error}


def failed_row(spec: SweepSpec, point: Point, error: str) -> Row:
    """A point that could not be computed: ``unknown`` with the error, never dropped."""
    return make_row(spec, point, {"verdict": "unknown"}, " ".join(error.split()) or "failed")


def csv_text(spec: SweepSpec, rows: Iterable[Row]) -> str:
    """The CSV text: the header, then ``rows`` as given (the caller orders them)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns(spec), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def write_table(path: Path, spec: SweepSpec, rows: Iterable[Row]) -> None:
    """Write the table atomically (a temporary file renamed: a reader never sees half)."""
    from viscert.report.atomic_files import write_texts

    try:
        write_texts({path: csv_text(spec, rows)})
    except OSError as err:
        raise ParameterError("--out", str(path), f"a writable path ({err.strerror})") from err


def read_rows(path: Path, spec: SweepSpec) -> dict[PointKey, Row]:
    """The rows of an existing table of this SPEC by point (none if ``path`` does not exist).

    ParameterError "--out" when the file is not such a table: another header, a row of
    another question or options, a row of a point outside the SPEC, or a point twice.
    """
    from viscert.models.map_format import read_limited

    if not path.exists():
        return {}
    data = read_limited(path, "--out", MAX_TABLE_BYTES)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ParameterError("--out", str(path), f"a UTF-8 CSV table ({err.reason})") from err
    reader = csv.DictReader(io.StringIO(text, newline=""))
    if tuple(reader.fieldnames or ()) != columns(spec):
        raise ParameterError(
            "--out", str(path), "a table of this SPEC's columns (or a new file) to resume"
        )
    wanted = {point_key(p) for p in spec.points()}
    rows: dict[PointKey, Row] = {}
    for number, row in enumerate(reader, start=2):
        if None in row or any(v is None for v in row.values()):
            raise ParameterError("--out", f"{path}:{number}", "a row with one cell per column")
        key = row_key(row)
        if row["spec_digest"] != spec.digest():
            raise ParameterError(
                "--out", f"{path}:{number}", "rows of this SPEC's question and options"
            )
        if key not in wanted or key in rows:
            raise ParameterError(
                "--out", f"{path}:{number}", "each row a distinct point of this SPEC"
            )
        rows[key] = row
    return rows
