"""Every notebook in notebooks/ runs top to bottom without error AND reproduces the outputs
and figures stored in it, so none of them rots or goes blank.

The notebooks are collected by glob at import time: a new notebook is picked up without
editing this file. Each runs in a fresh ``python3`` kernel with the repository root as its
working directory, as a reader would run it. What "reproduces" means (the normalisation) is
in tests/notebook_runner.py; ``make notebooks`` refreshes the stored outputs.
"""

from __future__ import annotations

import copy
from pathlib import Path

import nbformat
import pytest
from notebook_runner import ROOT, addresses, differences, execute, figures, notebooks

NOTEBOOKS = notebooks()
REFRESH = "run `make notebooks` and commit the notebook"


def test_notebooks_exist() -> None:
    assert NOTEBOOKS, f"no notebook found under {ROOT / 'notebooks'}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_reproduces_its_stored_outputs(path: Path) -> None:
    stored = nbformat.read(path, as_version=4)
    assert not addresses(stored), f"{path.name}: memory addresses in outputs {addresses(stored)}"
    assert figures(stored) > 0, f"{path.name}: no figure stored; every notebook draws its result"
    fresh = execute(path)  # raises CellExecutionError on the first failing cell
    errors = [
        output
        for cell in fresh.cells
        if cell.cell_type == "code"
        for output in cell.get("outputs", [])
        if output.get("output_type") == "error"
    ]
    assert not errors, f"{path.name}: {errors[0]['ename']}: {errors[0]['evalue']}"
    found = differences(stored, fresh)
    assert not found, f"{path.name}: stored outputs differ from a fresh run ({REFRESH}):\n" + (
        "\n".join(found)
    )


# The comparison itself, on a hand-made notebook: each normalisation forgives exactly its case.


def _notebook(
    text: str, *, tags: tuple[str, ...] = (), png: str = "iVBORw0KGgo="
) -> nbformat.NotebookNode:
    cell = nbformat.v4.new_code_cell("print(x)", metadata={"tags": list(tags)})
    cell.outputs = [
        nbformat.v4.new_output("stream", name="stdout", text=text[: len(text) // 2]),
        nbformat.v4.new_output("stream", name="stdout", text=text[len(text) // 2 :]),
        nbformat.v4.new_output("display_data", data={"image/png": png, "text/plain": "<Figure>"}),
    ]
    cell.execution_count = 1
    return nbformat.v4.new_notebook(cells=[cell])


def test_a_changed_number_or_figure_is_a_difference() -> None:
    stored = _notebook("k1 = 1.4698\n")
    assert differences(stored, _notebook("k1 = 1.4698\n")) == []
    assert differences(stored, _notebook("k1 = 1.4699\n"))
    assert differences(stored, _notebook("k1 = 1.4698\n", png="iVBORw0KGgp="))


def test_split_streams_and_execution_counts_are_not_differences() -> None:
    stored = _notebook("abcdef\n")
    fresh = copy.deepcopy(stored)
    fresh.cells[0].execution_count = 7
    fresh.cells[0].outputs[0].text, fresh.cells[0].outputs[1].text = "a", "bcdef\n"
    assert differences(stored, fresh) == []


def test_only_durations_are_masked_outside_tagged_cells() -> None:
    stored = _notebook("SDP 0.12 s, check 35 ms, R_L = 1.2 m\n")
    assert differences(stored, _notebook("SDP 0.31 s, check 4 ms, R_L = 1.2 m\n")) == []
    assert differences(stored, _notebook("SDP 0.31 s, check 4 ms, R_L = 1.3 m\n"))


def test_a_nondeterministic_cell_still_checks_its_words_and_figures() -> None:
    tag = ("nondeterministic",)
    stored = _notebook("inner 0.9712, outer 0.981\n", tags=tag)
    assert differences(stored, _notebook("inner 0.9733, outer 0.975\n", tags=tag, png="x")) == []
    assert differences(stored, _notebook("inner 0.9733, outer 0.975 (partial)\n", tags=tag))
    no_figure = _notebook("inner 0.9712, outer 0.981\n", tags=tag)
    del no_figure.cells[0].outputs[2]
    assert differences(stored, no_figure)


def test_a_memory_address_is_found() -> None:
    assert addresses(_notebook("<Line2D at 0x7f3a2c1b9e50>\n")) == ["0x7f3a2c1b9e50"]
    assert addresses(_notebook("0x12 is small\n")) == []
