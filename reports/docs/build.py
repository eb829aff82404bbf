"""Build the HTML documentation: the API reference from the docstrings of the public ``viscert``
surface and every notebook rendered with its stored outputs and figures; warnings are errors.

    .venv/bin/python reports/docs/build.py            # into build/docs; open build/docs/index.html
    .venv/bin/python reports/docs/build.py OUT_DIR

Sphinx wants every page under one source folder, and the notebooks live in notebooks/: the
sources are staged into a sibling folder of the output (``OUT_DIR-src``: this folder's pages,
the notebooks, and ``api.rst`` generated from ``viscert.__all__``), so a notebook or a public
name added later appears in the docs without editing anything here. The API page groups the
names as the comments of ``viscert._HOME`` do (verify/__init__.py).
"""

from __future__ import annotations

import inspect
import re
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
DEFAULT_OUT = ROOT / "build" / "docs"
PAGES = ("conf.py", "index.md")
API_PAGE = "api.rst"
#: A group comment in the ``_HOME`` table of verify/__init__.py, e.g. ``    # one parameter set``.
GROUP = re.compile(r"^\s*#\s*(?P<title>[a-z][\w ,-]*)\s*$")
ENTRY = re.compile(r'^\s*"(?P<name>\w+)":\s*"viscert[\w.]*",')


def groups() -> list[tuple[str, list[str]]]:
    """The public names in the order and groups of the ``_HOME`` table."""
    import viscert

    text = (ROOT / "verify" / "__init__.py").read_text(encoding="utf-8")
    table = text.split("_HOME: dict[str, str] = {", 1)[1].split("\n}", 1)[0]
    out: list[tuple[str, list[str]]] = [("Other", [])]
    for line in table.splitlines():
        if match := GROUP.match(line):
            out.append((match["title"].capitalize(), []))
        elif match := ENTRY.match(line):
            out[-1][1].append(match["name"])
    listed = {name for _, names in out for name in names}
    out[0][1].extend(sorted(set(viscert.__all__) - listed))  # a name the table's parse missed
    return [(title, names) for title, names in out if names]


def _directive(name: str) -> str:
    import viscert

    value = getattr(viscert, name)
    if inspect.isclass(value):
        return f".. autoclass:: {name}\n"
    if inspect.isfunction(value):
        return f".. autofunction:: {name}\n"
    return _data_directive(name)


def _data_directive(name: str) -> str:
    """A constant is documented by the ``#:`` comment above it in its home module (autodata
    would look in ``viscert``'s own source and show the docstring of its type)."""
    import viscert
    from sphinx.pycode import ModuleAnalyzer

    docs = ModuleAnalyzer.for_module(viscert._HOME[name]).find_attr_docs()
    lines = docs.get(("", name), [f"See ``{viscert._HOME[name]}.{name}``."])
    body = "".join(f"   {line}\n" if line else "\n" for line in lines)
    return f".. data:: {name}\n\n{body}"


def api_page() -> str:
    """reStructuredText of the API reference: the package docstring, then each group."""
    lines = [
        "API reference",
        "=============",
        "",
        "Every name of ``viscert.__all__``, documented from its docstring; each is imported",
        "from its home module on first use (``import viscert`` itself is cheap).",
        "",
        ".. automodule:: viscert",
        "   :no-members:",
        "",
        ".. currentmodule:: viscert",
        "",
    ]
    for title, names in groups():
        lines += [title, "-" * len(title), ""]
        lines += [_directive(name) for name in names]
    return "\n".join(lines) + "\n"


def stage(source: Path) -> Path:
    """Copy the pages and the notebooks into ``source`` (emptied first), write the API page."""
    if source.exists():
        shutil.rmtree(source)
    (source / "notebooks").mkdir(parents=True)
    for page in PAGES:
        shutil.copy2(HERE / page, source / page)
    for notebook in sorted((ROOT / "notebooks").glob("*.ipynb")):
        shutil.copy2(notebook, source / "notebooks" / notebook.name)
    (source / API_PAGE).write_text(api_page(), encoding="utf-8")
    return source


def build(out: Path = DEFAULT_OUT) -> int:
    """Stage and build the HTML pages into ``out``; Sphinx's exit status (0: no warning)."""
    from sphinx.cmd.build import build_main

    out = out.resolve()
    source = stage(out.with_name(out.name + "-src"))
    doctrees = out.with_name(out.name + "-doctrees")
    return build_main(["-W", "--keep-going", "-q", "-b", "html", "-d", str(doctrees),
                       str(source), str(out)])


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_OUT
    status = build(target)
    if status == 0:
        print(f"docs: {target / 'index.html'}")
    raise SystemExit(status)
