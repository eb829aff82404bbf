"""Atomic writes: a reader sees the old files or the new ones, never a truncated or mixed set.

Each file is written to a temporary file in its own directory (same file system, so
:func:`os.replace` is atomic), flushed to disk, and renamed only once *every* file of the set
is complete; a failure or an interrupt before that removes the temporaries and leaves the old
files as they were. The renames of a set run with SIGINT blocked, so Ctrl-C cannot land
between the JSON and its YAML twin. A directory (a report) is built whole in a temporary
sibling and renamed into place.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
    """SIGINT held back (delivered on exit) where the platform allows it."""
    block = getattr(signal, "pthread_sigmask", None)
    if block is None:
        yield
        return
    old = block(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        block(signal.SIG_SETMASK, old)


def _temporary_beside(path: Path) -> Path:
    """An empty temporary file beside ``path`` with the mode a plain ``open`` would give
    (mkstemp makes it 0600; the renamed file must not be private where a new one is not)."""
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(handle, _file_mode(path))
    finally:
        os.close(handle)
    return Path(name)


def _file_mode(path: Path) -> int:
    """The mode of the file being replaced, or 0666 less the umask for a new one."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        return 0o666 & ~_umask()


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def write_texts(texts: Mapping[Path, str]) -> list[Path]:
    """Write every ``path: text`` of ``texts`` (UTF-8) as one atomic set; the paths written.

    The parent directories are created. Nothing is renamed until every text is on disk.
    """
    temporaries: dict[Path, Path] = {}
    try:
        for path in texts:
            path.parent.mkdir(parents=True, exist_ok=True)
            temporaries[path] = _temporary_beside(path)
        for path, text in texts.items():
            with open(temporaries[path], "w", encoding="utf-8") as handle:
                handle.write(text)
                handle.flush()
                os.fsync(handle.fileno())
        with _sigint_blocked():
            for path, temporary in temporaries.items():
                os.replace(temporary, path)
            temporaries.clear()
    finally:
        for temporary in temporaries.values():
            temporary.unlink(missing_ok=True)
    return list(texts)


def publish_files(staged: Mapping[Path, Path]) -> list[Path]:
    """Rename each finished ``temporary: final`` file into place, as one set (SIGINT held)."""
    with _sigint_blocked():
        for temporary, final in staged.items():
            os.replace(temporary, final)
    return list(staged.values())


def build_directory(target: Path, build: Callable[[Path], list[Path]]) -> list[Path]:
    """``build(tmp)`` writes files into a fresh temporary directory; they then land in ``target``.

    A new ``target`` is the temporary directory renamed; into an existing one (which may hold
    the user's other files, so it is never replaced whole) the files are renamed one by one
    as one set with SIGINT held. If ``build`` fails or is interrupted, nothing reaches
    ``target``. Returns the final paths of what ``build`` returned (paths inside ``tmp``).
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}."))
    try:
        staging.chmod(0o777 & ~_umask())  # mkdtemp makes it 0700; a new report is not private
        written = build(staging)
        finals = [target / p.relative_to(staging) for p in written]
        with _sigint_blocked():
            if not target.exists():
                os.replace(staging, target)
            else:
                for p, final in zip(written, finals, strict=True):
                    final.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(p, final)
        return finals
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def build_files(stem: Path, draw: Callable[[Path], list[Path]]) -> list[Path]:
    """``draw(tmp_stem)`` writes files named after a stem (``FILE.png``, ``FILE.svg``) in a
    temporary directory; they are then renamed beside ``stem`` as one set."""
    stem = Path(stem)
    directory = stem.absolute().parent
    written = build_directory(directory, lambda tmp: draw(tmp / stem.name))
    return [stem.parent / p.name for p in written]
