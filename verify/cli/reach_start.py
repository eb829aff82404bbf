"""``viscert reach --horizon T --from FILE``: a JSON box file as the tube's start set.

Accepted files (one JSON object, at most MAX_BOX_FILE_BYTES):

- ``{"lower": [x, y, beta], "upper": [x, y, beta]}``: a Cartesian box;
- ``{"rho": [lo, hi], "phi": [lo, hi], "theta": [lo, hi]}``: one polar box (the element
  format of ``reach --boxes``);
- ``{"boxes": [polar box, ...]}``: the ``reach --boxes`` output itself (other keys ignored),
  at most MAX_START_BOXES boxes.

Every error names the field (``from.lower``, ``from.boxes[3].rho``, ...): exit 2, no work done.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

from viscert.models.errors import ParameterError

#: Largest box file [bytes] and most boxes in it.
MAX_BOX_FILE_BYTES = 5_000_000
MAX_START_BOXES = 2000
#: The polar coordinates of a box and the open range each must lie in.
POLAR_RANGES = {
    "rho": (0.0, math.inf),
    "phi": (-math.pi, math.pi),
    "theta": (-math.inf, math.inf),
}

Start = tuple[Any, list[tuple[float, float, float]]]


def is_box_file(text: str) -> bool:
    """``--from`` names a file (rather than a state X,Y,BETA) when such a file exists."""
    return os.path.isfile(text)


def _interval(field: str, value: object, lo: float, hi: float) -> tuple[float, float]:
    """[a, b] with lo < a <= b < hi, finite; ParameterError naming ``field`` otherwise."""
    expected = f"[lo, hi], two finite numbers with {lo:g} < lo <= hi < {hi:g}"
    if not isinstance(value, list) or len(value) != 2:
        raise ParameterError(field, value, expected)
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in value):
        raise ParameterError(field, value, expected)
    a, b = float(value[0]), float(value[1])
    if not (math.isfinite(a) and math.isfinite(b) and lo < a <= b < hi):
        raise ParameterError(field, value, expected)
    return a, b


def _vector(field: str, value: object) -> tuple[float, float, float]:
    expected = "three finite numbers [x, y, beta]"
    if not isinstance(value, list) or len(value) != 3:
        raise ParameterError(field, value, expected)
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in value):
        raise ParameterError(field, value, expected)
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise ParameterError(field, value, expected)
    return out  # type: ignore[return-value]


def _polar(field: str, box: object) -> Start:
    from viscert.reachability.tube import polar_start

    if not isinstance(box, dict):
        raise ParameterError(field, box, 'an object {"rho": [..], "phi": [..], "theta": [..]}')
    spans = {}
    for key, (lo, hi) in POLAR_RANGES.items():
        if key not in box:
            raise ParameterError(f"{field}.{key}", None, "[lo, hi]")
        spans[key] = _interval(f"{field}.{key}", box[key], lo, hi)
    order = ("rho", "theta", "phi")  # the tube's polar state
    lower = tuple(spans[k][0] for k in order)
    upper = tuple(spans[k][1] for k in order)
    return polar_start(lower, upper)  # type: ignore[arg-type]


def _cartesian(table: dict[str, Any]) -> Start:
    from viscert.reachability.tube import cartesian_box

    lower = _vector("from.lower", table.get("lower"))
    upper = _vector("from.upper", table.get("upper"))
    if not all(a <= b for a, b in zip(lower, upper, strict=True)):
        raise ParameterError("from.upper", list(upper), "upper >= lower in every coordinate")
    corners = [tuple(upper[i] if (k >> i) & 1 else lower[i] for i in range(3)) for k in range(8)]
    centre = tuple(0.5 * (a + b) for a, b in zip(lower, upper, strict=True))
    return cartesian_box(lower, upper), [centre, *corners]  # type: ignore[list-item]


def read_start_boxes(path: str) -> list[Start]:
    """The start boxes of a box file (module docstring); ParameterError naming the field."""
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_BOX_FILE_BYTES + 1)
    except OSError as err:
        raise ParameterError("from", path, f"a readable box file ({err.strerror})") from err
    if len(data) > MAX_BOX_FILE_BYTES:
        raise ParameterError("from", path, f"a box file of at most {MAX_BOX_FILE_BYTES} bytes")
    try:
        table = json.loads(data.decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError) as err:
        raise ParameterError("from", path, f"a JSON box file ({err})") from err
    if not isinstance(table, dict):
        raise ParameterError("from", path, 'a JSON object (a box or {"boxes": [...]})')
    if "lower" in table or "upper" in table:
        return [_cartesian(table)]
    if "boxes" in table:
        boxes = table["boxes"]
        if not isinstance(boxes, list) or not 1 <= len(boxes) <= MAX_START_BOXES:
            raise ParameterError(
                "from.boxes", type(boxes).__name__, f"a list of 1 to {MAX_START_BOXES} boxes"
            )
        return [_polar(f"from.boxes[{i}]", box) for i, box in enumerate(boxes)]
    if "rho" in table:
        return [_polar("from", table)]
    raise ParameterError(
        "from", path, 'a box: keys "lower"/"upper", "rho"/"phi"/"theta" or "boxes"'
    )


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")
