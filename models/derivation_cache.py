"""A per-machine cache of derived symbolic objects, so that code generation runs once per machine.

Deriving hdot on every face (the closed loop's trigsimp, then collect) takes seconds of sympy;
its result depends only on the generating sources and on sympy. :func:`cached` stores a value
(pickled) under a key made of

* :func:`source_key`: the SHA-256 of every ``.py`` file of :mod:`viscert.models` (the sources
  that generate the cached objects) and of the extra ``sources`` a caller outside the models
  names (e.g. the interval code generator), plus the sympy, numpy and Python versions;
* the caller's name of the value (e.g. ``("face_split", "los", repr(face))``).

A file is trusted only if it starts with :data:`MAGIC`, its SHA-256 checksum matches its
payload and the name stored inside equals the name asked for; anything else (truncated,
corrupt, stale, a hash collision of file names) is rebuilt and rewritten. Writes go to a
temporary file in the same folder and are renamed into place (``os.replace`` is atomic), so two
processes racing on one key both end with a whole file, the same one either way.

The folder is ``$VISCERT_CACHE_DIR`` if set (tests point it at a temporary folder), else
``$XDG_CACHE_HOME/viscert``, else ``~/.cache/viscert``; ``VISCERT_CACHE_DIR=off`` disables the
cache. The checksum guards against corruption, not against someone who can write to the
user's own cache folder (pickle runs code on load: the folder must be the user's own).
A cache that cannot be written (read-only home) only costs time, never a failure.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import sys
import tempfile
from collections.abc import Callable, Hashable
from functools import cache
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

#: Environment variable naming the cache folder ("off": no cache).
CACHE_ENV = "VISCERT_CACHE_DIR"
#: The value of :data:`CACHE_ENV` that disables the cache.
CACHE_OFF = "off"
#: First bytes of every cache file (a format version: bump it when the layout changes).
MAGIC = b"viscert-cache-1\n"
_DIGEST = hashlib.sha256().digest_size


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is disabled."""
    named = os.environ.get(CACHE_ENV)
    if named is not None:
        return None if named.strip().lower() == CACHE_OFF else Path(named).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "viscert"


def _model_sources() -> tuple[str, ...]:
    """The generating sources of the models: every .py file of this package."""
    return tuple(sorted(str(p) for p in Path(__file__).parent.glob("*.py")))


@cache
def source_key(sources: tuple[str, ...] = ()) -> str:
    """SHA-256 of the model sources, the extra ``sources`` (paths) and the sympy, numpy and
    Python versions."""
    import numpy

    digest = hashlib.sha256()
    versions = f"sympy {_sympy_version()}; numpy {numpy.__version__}; python {sys.version}"
    digest.update(versions.encode())
    for name in (*_model_sources(), *sorted(sources)):
        path = Path(name)
        digest.update(f"\0{path.parent.name}/{path.name}\0".encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _sympy_version() -> str:
    """sympy's version without importing sympy (~0.4 s: a warm process never imports it); the
    installed distribution's metadata, or sympy's own attribute where there is none."""
    from importlib import metadata

    try:
        return metadata.version("sympy")
    except metadata.PackageNotFoundError:
        import sympy

        return str(sympy.__version__)


def _file_of(folder: Path, name: Hashable, sources: tuple[str, ...]) -> Path:
    tag = hashlib.sha256(repr(name).encode()).hexdigest()[:40]
    return folder / source_key(sources)[:40] / f"{tag}.pickle"


def _load(path: Path, name: Hashable) -> tuple[bool, object]:
    """(True, value) if ``path`` holds a whole, uncorrupted entry for ``name``."""
    try:
        blob = path.read_bytes()
    except OSError:
        return False, None
    head, checksum = blob[: len(MAGIC)], blob[len(MAGIC) : len(MAGIC) + _DIGEST]
    payload = blob[len(MAGIC) + _DIGEST :]
    if head != MAGIC or hashlib.sha256(payload).digest() != checksum:
        return False, None
    try:
        stored_name, value = pickle.loads(payload)
    except Exception:  # a checksum-valid but unreadable payload (another sympy): rebuild
        return False, None
    return (stored_name == repr(name)), value


def _store(path: Path, name: Hashable, value: object) -> None:
    """Write the entry atomically (temporary file + rename); silently skip on OSError."""
    try:
        payload = pickle.dumps((repr(name), value), protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError):
        return  # not picklable: this value is simply not cached
    blob = MAGIC + hashlib.sha256(payload).digest() + payload
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".pickle")
        try:
            with os.fdopen(fd, "wb") as handle:
                handle.write(blob)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        return


def cached(name: Hashable, build: Callable[[], T], *, sources: tuple[str, ...] = ()) -> T:
    """The value ``build()`` for ``name``, from the cache when a valid entry exists.

    ``name`` must identify the value completely given the generating sources (its ``repr`` is
    stored and compared); ``build`` must be deterministic. ``sources``: paths of files outside
    the models whose code also shapes the value (they join the key).
    """
    folder = cache_dir()
    if folder is None:
        return build()
    path = _file_of(folder, name, tuple(sorted(sources)))
    found, value = _load(path, name)
    if found:
        return value  # type: ignore[return-value]  # stored by this function for this name
    value = build()
    _store(path, name, value)
    return value
