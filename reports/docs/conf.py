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


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _literal_bars)
