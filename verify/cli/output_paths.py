"""Output locations are checked before any work: a run of 5-40 s must not end in a crash.

A directory option (``--out``, ``--report``) must be a writable directory or a path that can be
created under one; a file option (``--plot`` stems, ``--sos-file``) must not be a directory and
its directory must be writable, since the files are written beside it and renamed
(:mod:`viscert.report.atomic_files`). Nothing is created here.
"""

from __future__ import annotations

import os
from pathlib import Path

from viscert.models.errors import ParameterError


def _creatable_under(field: str, path: Path) -> None:
    """The nearest existing ancestor of ``path`` is a writable directory."""
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ParameterError(field, str(path), f"a path under a directory ({ancestor} is a file)")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ParameterError(field, str(path), f"a path under a writable directory ({ancestor})")


def check_output_dir(field: str, value: str) -> Path:
    """``value`` as a directory that exists and is writable, or that can be created."""
    if value == "":
        raise ParameterError(field, value, "a directory path")
    path = Path(value)
    if path.exists():
        if not path.is_dir():
            raise ParameterError(field, value, "a directory (it is a file)")
        if not os.access(path, os.W_OK | os.X_OK):
            raise ParameterError(field, value, "a writable directory")
    else:
        _creatable_under(field, path.absolute())
    return path


def check_output_file(field: str, value: str | Path) -> Path:
    """``value`` as a file that can be (re)written by a rename in its directory."""
    path = Path(value)
    if str(value) == "" or path.name in ("", ".", ".."):
        raise ParameterError(field, str(value), "a file path")
    if path.is_dir():
        raise ParameterError(field, str(value), "a file path (it is a directory)")
    parent = path.absolute().parent
    if parent.exists():
        if not parent.is_dir():
            raise ParameterError(field, str(value), f"a path in a directory ({parent} is a file)")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise ParameterError(field, str(value), f"a path in a writable directory ({parent})")
    else:
        _creatable_under(field, path.absolute())
    return path


def check_plot_stem(field: str, value: str) -> Path:
    """A ``--plot FILE`` stem: FILE.png and FILE.svg must both be writable."""
    path = check_output_file(field, value)
    for suffix in (".png", ".svg"):  # the figure writers replace the suffix of FILE
        check_output_file(field, path.with_suffix(suffix))
    return path
