"""Execute the notebooks, and store or check their outputs: one runner for the tests and
``make notebooks``.

The notebooks are stored WITH their outputs and figures (a reader sees them on the repository
page and in the docs), and a fresh run must reproduce them, so they can neither rot nor go
blank. What is compared, cell by cell, is every output after this normalisation, and nothing
else is forgiven:

- execution counts are dropped (they number the runs, not the results);
- consecutive stream outputs of one stream are joined (a kernel may deliver a print in pieces);
- a wall-clock duration in text ("1.2 s", "35 ms", see :data:`DURATION`) reads ``<duration>``;
- in a cell tagged ``nondeterministic`` (a result computed under a wall-clock budget, which a
  busy machine may cut short) every digit reads ``#`` and an image is compared by its kind
  only: the text around the numbers and the presence of each figure are still checked.

Text, Markdown, LaTeX and HTML are compared exactly, and figures by their PNG bytes: the
notebooks draw with fixed PNG metadata (no "Software" stamp), seeded randomness and pinned
libraries, so a re-run writes the same bytes. Run as a script to refresh the stored outputs::

    .venv/bin/python tests/notebook_runner.py              # every notebook, in place
    .venv/bin/python tests/notebook_runner.py notebooks/02_ultimate_bound.ipynb
    .venv/bin/python tests/notebook_runner.py --check      # compare only, exit 1 on a diff
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError
from nbformat import NotebookNode

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
#: Seconds any one cell may run.
CELL_TIMEOUT_S = 300
KERNEL = "python3"
#: The tag of a cell whose numbers depend on the machine's speed (see the module docstring).
NONDETERMINISTIC = "nondeterministic"
#: A wall-clock duration as the notebooks print one: a number, then s, ms or us.
DURATION = re.compile(r"(?<![\w.])\d+(?:\.\d+)?(?:e[-+]?\d+)?\s?(?:s|ms|us|µs)\b")
#: A memory address (``<object at 0x7f...>``): never the same twice, never a result.
ADDRESS = re.compile(r"\b0x[0-9a-fA-F]{6,}\b")
IMAGE_PREFIX = "image/"


def notebooks() -> list[Path]:
    """Every notebook of notebooks/, in name order."""
    return sorted(NOTEBOOK_DIR.glob("*.ipynb"))


def execute(path: Path) -> NotebookNode:
    """Run ``path`` top to bottom in a fresh kernel, from the repository root, and return the
    executed notebook (raises ``CellExecutionError`` at the first failing cell)."""
    notebook = nbformat.read(path, as_version=4)
    client = NotebookClient(
        notebook,
        timeout=CELL_TIMEOUT_S,
        kernel_name=KERNEL,
        resources={"metadata": {"path": str(ROOT)}},
        allow_errors=False,
        record_timing=False,  # no per-cell timestamps in the stored file
    )
    client.execute()
    return notebook


def _join_streams(outputs: Sequence[Any]) -> list[dict[str, Any]]:
    """Outputs as plain dicts without execution counts, consecutive same-stream text joined."""
    joined: list[dict[str, Any]] = []
    for output in outputs:
        item = {k: v for k, v in dict(output).items() if k != "execution_count"}
        if "data" in item:
            item["data"] = dict(item["data"])
        if "metadata" in item:
            item["metadata"] = dict(item["metadata"])
        previous = joined[-1] if joined else None
        if (
            previous is not None
            and item.get("output_type") == "stream"
            and previous.get("output_type") == "stream"
            and previous.get("name") == item.get("name")
        ):
            previous["text"] = _text(previous["text"]) + _text(item["text"])
        else:
            joined.append(item)
    return joined


def _text(value: str | Sequence[str]) -> str:
    return value if isinstance(value, str) else "".join(value)


def _normalise_text(text: str, masked: bool) -> str:
    text = DURATION.sub("<duration>", text)
    return re.sub(r"\d", "#", text) if masked else text


def normalised_outputs(cell: NotebookNode) -> list[dict[str, Any]]:
    """The outputs of one code cell as the comparison sees them (see the module docstring)."""
    masked = NONDETERMINISTIC in cell.get("metadata", {}).get("tags", [])
    result = []
    for item in _join_streams(cell.get("outputs", [])):
        if "text" in item:
            item["text"] = _normalise_text(_text(item["text"]), masked)
        for mime, value in list(item.get("data", {}).items()):
            if mime.startswith(IMAGE_PREFIX) and masked:
                item["data"][mime] = "<image>"
            elif not mime.startswith(IMAGE_PREFIX) or mime == "image/svg+xml":
                item["data"][mime] = _normalise_text(_text(value), masked)
            else:
                item["data"][mime] = _text(value).strip()  # base64: line breaks are layout
        result.append(item)
    return result


def _code_cells(notebook: NotebookNode) -> list[NotebookNode]:
    return [cell for cell in notebook.cells if cell.cell_type == "code"]


def _first_difference(stored: Any, fresh: Any) -> str:
    """A short description of where two normalised output lists part."""
    a, b = repr(stored), repr(fresh)
    same = (i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y)
    at = next(same, min(len(a), len(b)))
    window = slice(max(0, at - 60), at + 60)
    return f"stored ...{a[window]}... | fresh ...{b[window]}..."


def differences(stored: NotebookNode, fresh: NotebookNode) -> list[str]:
    """One message per code cell whose normalised outputs differ (empty: they match)."""
    old, new = _code_cells(stored), _code_cells(fresh)
    if len(old) != len(new):
        return [f"{len(old)} code cells stored, {len(new)} executed"]
    messages = []
    for index, (a, b) in enumerate(zip(old, new, strict=True)):
        if a.source != b.source:
            messages.append(f"code cell {index}: the source changed between the two notebooks")
            continue
        left, right = normalised_outputs(a), normalised_outputs(b)
        if left != right:
            first = a.source.splitlines()[0] if a.source else ""
            messages.append(f"code cell {index} ({first!r}): {_first_difference(left, right)}")
    return messages


def addresses(notebook: NotebookNode) -> list[str]:
    """The memory addresses printed in a notebook's outputs (there must be none)."""
    found = []
    for cell in _code_cells(notebook):
        for item in normalised_outputs(cell):
            texts = [item.get("text", "")]
            texts += [v for k, v in item.get("data", {}).items() if not k.startswith(IMAGE_PREFIX)]
            found += [m.group(0) for t in texts for m in ADDRESS.finditer(str(t))]
    return found


def figures(notebook: NotebookNode) -> int:
    """How many image outputs the notebook holds."""
    return sum(
        1
        for cell in _code_cells(notebook)
        for output in cell.get("outputs", [])
        for mime in output.get("data", {})
        if mime.startswith(IMAGE_PREFIX)
    )


def store(notebook: NotebookNode, path: Path) -> None:
    """Write the executed notebook over ``path`` atomically (temporary file, then rename)."""
    from viscert.report.atomic_files import write_texts

    write_texts({path: nbformat.writes(notebook) + "\n"})


def main(argv: Sequence[str] | None = None) -> int:
    """Refresh (default) or check the stored outputs of the given notebooks (default: all).

    A notebook that fails to execute is reported and left as stored; the others still run.
    Exit 1 when any notebook failed (or, with --check, differs)."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n", 1)[0])
    parser.add_argument("paths", nargs="*", type=Path, help="notebooks (default: all)")
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 on a diff")
    args = parser.parse_args(argv)
    paths = [p.resolve() for p in args.paths] or notebooks()
    failed = 0
    for path in paths:
        start = time.perf_counter()
        print(f"executing {path.name} ...", file=sys.stderr, flush=True)
        try:
            fresh = execute(path)
        except CellExecutionError as error:  # keep the stored file; go on with the others
            failed += 1
            print(f"  {path.name}: FAILED, not stored: {str(error)[-2000:]}", file=sys.stderr)
            continue
        seconds = time.perf_counter() - start
        if args.check:
            found = differences(nbformat.read(path, as_version=4), fresh)
            failed += bool(found)
            for message in found:
                print(f"  {path.name}: {message}", file=sys.stderr)
        else:
            store(fresh, path)
        print(f"  {path.name}: {seconds:.1f} s", file=sys.stderr, flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
