"""Sphinx configuration of the viscert documentation (built by reports/docs/build.py).

Sphinx rather than MkDocs: the docstrings of the public surface are written with Sphinx roles
(:class:`Scenario`, :func:`certify`, :data:`METHODS`) and numpydoc sections, which autodoc and
napoleon render as links and parameter tables as they stand; myst-nb renders the notebooks
from their stored outputs (no execution, no pandoc).
"""

from __future__ import annotations

import re

project = "viscert"
author = "the viscert authors"
copyright = "the viscert authors"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "myst_nb",
]

# The notebooks are shown as stored: their outputs are checked against a fresh run by
# tests/test_notebooks.py, so the docs build never executes them.
nb_execution_mode = "off"
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

napoleon_google_docstring = False
napoleon_numpy_docstring = True
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "show-inheritance": False}

html_theme = "furo"
html_title = "viscert"
html_static_path: list[str] = []
exclude_patterns = ["_build", "build.py", "**.ipynb_checkpoints"]
# Pages are reproducible: no "last updated" stamp, no source copies to drift.
html_last_updated_fmt = None
html_copy_source = False
html_show_sourcelink = False

# The docstrings write absolute values as |u_L| <= u_LM, as the code and the paper do; reST would
# read |u_L| as a substitution reference (an error). Escape every bar of a docstring instead (no
# docstring of the public surface holds a reST table).
_BAR = re.compile(r"(?<!\\)\|")


def _literal_bars(app, what, name, obj, options, lines: list[str]) -> None:
    lines[:] = [_BAR.sub(r"\\|", line) for line in lines]


# numpydoc reads ``name : TYPE``; the docstrings here write ``name : what it is`` (a sentence).
# Such an entry of a Parameters section becomes ``name`` with the sentence as its description,
# so napoleon renders "name - what it is" instead of a sentence in the type's place.
_ENTRY = re.compile(r"^(?P<indent>\s*)(?P<name>\*{0,2}\w+(?:, \*{0,2}\w+)*) : (?P<text>.+)$")
_SENTENCE_WORDS = 3


def _is_heading(lines: list[str], i: int) -> bool:
    below = lines[i + 1].strip() if i + 1 < len(lines) else ""
    return bool(lines[i].strip()) and len(below) >= 3 and set(below) == {"-"}


def _described_parameters(app, what, name, obj, options, lines: list[str]) -> None:
    out: list[str] = []
    in_parameters = False
    for i, line in enumerate(lines):
        if _is_heading(lines, i):
            in_parameters = line.strip() in ("Parameters", "Other Parameters")
        entry = _ENTRY.match(line) if in_parameters else None
        if entry and len(entry["text"].split()) >= _SENTENCE_WORDS:
            out += [entry["indent"] + entry["name"], entry["indent"] + "    " + entry["text"]]
        else:
            out.append(line)
    lines[:] = out


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _literal_bars)
    # before napoleon (priority 500) reads the sections
    app.connect("autodoc-process-docstring", _described_parameters, priority=400)
